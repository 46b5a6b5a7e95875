// Fuzz targets: every reader of files facerig takes from elsewhere, each as one function
// from bytes. Built two ways: with libFuzzer under clang (FACERIG_FUZZ=ON, one binary per
// target), and into facerig_fuzz_replay, which ctest runs over tests/fuzz/corpus on every
// test run (GCC too). A reader may refuse (facerig::Error); anything else is a finding.
#pragma once
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace facerig::fuzz {

// The targets' names: ply obj glb gltf markers layout session model poses png.
const std::vector<std::string>& target_names();
// Runs one input through a target; throws std::runtime_error("finding: ...") when the
// reader fails other than by facerig::Error.
void run_target(const std::string& target, const uint8_t* data, size_t size);
// Writes a few valid inputs per target (the start of the seed corpus).
void write_seeds(const std::filesystem::path& dir);

}  // namespace facerig::fuzz
