// Named landmarks on a scan (docs/landmarks.md): `ibug0`..`ibug67` (the 68-point
// iBUG/Multi-PIE markup) or layout marker names, in the scan's units.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace facerig {

struct Landmark {
  std::string name;  // empty: a row of a file that gives no names (see name_landmarks)
  Vec3 p;
};

// CSV `name,x,y,z`, or bare `x,y,z` as some tools write it (MeshMonk's demo landmarks):
// those rows come back with an empty name, to be named by a preset or by hand. A header
// line is optional; blank lines and `#` comments skipped; a UTF-8 BOM is ignored. A file
// mixes not the two kinds. Throws Error naming the file and line.
std::vector<Landmark> read_landmark_rows(const std::filesystem::path& path);
// The same, refusing rows without names (with a message that says how to name them).
std::vector<Landmark> read_landmarks(const std::filesystem::path& path);
// Writes `name,x,y,z` (with its header), atomically.
void write_landmarks(const std::filesystem::path& path, const std::vector<Landmark>& landmarks);

// The names of a landmark file's rows, in order, for files that give none.
struct LandmarkPreset {
  std::string id;     // meshmonk5, ibug68, ibug51
  std::string label;  // for a button
  std::vector<std::string> names;
};
const std::vector<LandmarkPreset>& landmark_presets();
// Names `rows` in order: a preset id, or a comma list of names. Throws Error when the
// counts differ or the preset is unknown (the message lists the presets).
void name_landmarks(std::vector<Landmark>& rows, const std::string& preset_or_names);
// Where an iBUG landmark is on the face ("right eye: inner corner", right and left the
// subject's own); "" for other names.
std::string landmark_description(const std::string& name);

}  // namespace facerig
