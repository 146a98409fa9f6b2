#include "test_data.h"

#include <cstdlib>
#include <stdexcept>

namespace omni::testing {

std::string MakeTempDir() {
  const char* base = std::getenv("TMPDIR");
  std::string templ = std::string(base ? base : "/tmp") + "/omni_test_XXXXXX";
  if (::mkdtemp(templ.data()) == nullptr) throw std::runtime_error("mkdtemp failed for " + templ);
  return templ;
}

}  // namespace omni::testing
