// libFuzzer target: arbitrary bytes as the YAML files users write for the commands: a VIO config
// (`omni vio --config`), a depth config (`omni depth --config`), a live config (`omni live
// --config`), a record config (`omni record --config`) and a sweep (`omni batch sweep`), each
// through the loader the command calls. The first byte picks the reader; the rest is the file.
// The file sits in a private folder beside stand-ins for what a sweep names (two logs, their
// ground truths, a cloud, a VIO and a depth config), so path checks can succeed.
// Properties: an options file the reader accepts, dumped (--dump-config) and read again, dumps the
// same; an accepted sweep expands to the number of jobs its grid says (logs x product of the axes).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "omni/batch/sweep.h"
#include "omni/core/file_util.h"
#include "omni/core/options_schema.h"
#include "omni/depth/batch_depth.h"
#include "omni/live/live.h"
#include "omni/recorder/recorder.h"
#include "omni/vio/batch_vio.h"

using namespace omni;

namespace {

const std::string& Dir() {
  static const std::string dir = [] {
    char t[] = "/tmp/omni_fuzz_options.XXXXXX";
    const std::string d = mkdtemp(t);
    for (const char* f : {"a.mcap", "b.mcap", "a.gt.tum", "b.gt.tum", "a.ply"}) (void)WriteFileAtomically(d + "/" + f, "");
    (void)WriteFileAtomically(d + "/vio.yaml", "max_features: 80\n");
    (void)WriteFileAtomically(d + "/depth.yaml", "every: 2\n");
    return d;
  }();
  return dir;
}

// Accepted options dump, reload from the dump, and dump the same text.
template <typename Options>
void RoundTrip(const Options& loaded) {
  const std::string dump = DumpOptionsYaml(loaded);
  const std::string path = Dir() + "/dump.yaml";
  if (!WriteFileAtomically(path, dump).ok()) return;
  Options back;
  const Status s = LoadOptionsYaml(path, &back);
  if (!s.ok()) {
    std::fprintf(stderr, "the dump does not read back: %s\n%s\n", s.ToString().c_str(), dump.c_str());
    std::abort();
  }
  if (DumpOptionsYaml(back) != dump) {
    std::fprintf(stderr, "the dump reads back different:\n%s\n----\n%s\n", dump.c_str(), DumpOptionsYaml(back).c_str());
    std::abort();
  }
}

template <typename Options>
void Check(const std::string& path) {
  Options o;
  if (LoadOptionsYaml(path, &o).ok()) RoundTrip(o);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::string path = Dir() + "/input.yaml";
  if (!WriteFileAtomically(path, text).ok()) return 0;
  switch (data[0] % 5) {
    case 0: Check<vio::VioConfig>(path); break;
    case 1: Check<depth::DepthConfig>(path); break;
    case 2: {
      live::LiveOptions o;
      (void)live::LoadLiveConfig(path, &o);
      break;
    }
    case 3: {
      Result<recorder::RecordOptions> o = recorder::LoadRecordOptions(path);
      if (o.ok()) RoundTrip(*o);
      break;
    }
    case 4: {
      Result<batch::Sweep> s = batch::LoadSweep(path);
      if (!s.ok()) break;
      size_t jobs = s->logs.size();  // Saturated at 1e6: LoadSweep must refuse more than 10000.
      for (const auto& a : s->grid) jobs = jobs > 1000000 / a.values.size() ? 1000001 : jobs * a.values.size();
      if (jobs > 10000) std::abort();
      if (batch::ExpandJobs(*s).size() != jobs) std::abort();
      break;
    }
  }
  return 0;
}
