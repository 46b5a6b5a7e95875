// Replays a corpus through the fuzz targets, as ctest does on every run:
//   facerig_fuzz_replay TARGET FILE_OR_DIR...   every file through TARGET
//   facerig_fuzz_replay --write-seeds DIR        writes the seed inputs
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <vector>

#include "tests/fuzz/targets.h"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  if (argc == 3 && std::string(argv[1]) == "--write-seeds") {
    facerig::fuzz::write_seeds(argv[2]);
    return 0;
  }
  if (argc < 3) {
    std::fprintf(stderr, "usage: facerig_fuzz_replay TARGET FILE_OR_DIR... | --write-seeds DIR\n");
    return 2;
  }
  const std::string target = argv[1];
  std::vector<fs::path> files;
  for (int i = 2; i < argc; ++i) {
    if (fs::is_directory(argv[i])) {
      for (const auto& e : fs::recursive_directory_iterator(argv[i]))
        if (e.is_regular_file()) files.push_back(e.path());
    } else {
      files.push_back(argv[i]);
    }
  }
  std::sort(files.begin(), files.end());
  int findings = 0;
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    try {
      facerig::fuzz::run_target(target, reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s: %s\n", f.c_str(), e.what());
      ++findings;
    }
  }
  std::printf("%s: %zu inputs replayed, %d findings\n", target.c_str(), files.size(), findings);
  return findings ? 1 : 0;
}
