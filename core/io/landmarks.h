// Named landmarks on a scan (docs/landmarks.md): `ibug0`..`ibug67` (the 68-point
// iBUG/Multi-PIE markup) or layout marker names, in the scan's units.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace facerig {

struct Landmark {
  std::string name;
  Vec3 p;
};

// CSV `name,x,y,z` (a header line is optional; blank lines and `#` comments skipped; a
// UTF-8 BOM is ignored). Throws Error naming the file and line.
std::vector<Landmark> read_landmarks(const std::filesystem::path& path);
// Writes the same format (with its header), atomically.
void write_landmarks(const std::filesystem::path& path, const std::vector<Landmark>& landmarks);

}  // namespace facerig
