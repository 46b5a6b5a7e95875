// libFuzzer entry point for one target (FACERIG_FUZZ_TARGET names it).
#include <cstdlib>
#include <cstdio>
#include <stdexcept>

#include "tests/fuzz/targets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    facerig::fuzz::run_target(FACERIG_FUZZ_TARGET, data, size);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    std::abort();  // a finding: libFuzzer saves the input
  }
  return 0;
}
