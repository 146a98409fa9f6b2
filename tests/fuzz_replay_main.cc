// Replays the inputs under a folder through a libFuzzer target's entry point, compiled as a normal
// test (g++, no fuzzing engine): every finding a fuzzer made stays fixed.
//   fuzz_replay_<target> DIR...
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int main(int argc, char** argv) {
  int files = 0;
  for (int i = 1; i < argc; ++i) {
    if (!std::filesystem::is_directory(argv[i])) {
      std::fprintf(stderr, "fuzz replay: '%s' is not a folder\n", argv[i]);
      return 1;
    }
    for (const auto& e : std::filesystem::directory_iterator(argv[i])) {
      if (!e.is_regular_file()) continue;
      std::ifstream f(e.path(), std::ios::binary);
      const std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
      LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
      ++files;
    }
  }
  std::printf("fuzz replay: %d inputs, no crash\n", files);
  return files > 0 ? 0 : 1;  // An empty folder is a mistake, not a pass.
}
