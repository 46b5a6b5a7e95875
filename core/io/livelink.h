// Live Link Face takes: ARKit blendshape curves as Epic's iPhone app records them (CSV).
// Columns are read by header name (apps and versions order them differently); Timecode
// is HH:MM:SS:FF.fff, on a 60 fps timecode as the app keeps it, or on a studio's 24, 25,
// 30, 48 or 50 fps one (a take synced to the cameras), told by the frame numbers it shows
// once it spans two seconds; a tracking-lost row (`<timecode>,0`) is skipped and counted.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace facerig {

struct LiveLinkTake {
  std::vector<std::string> shapes;  // the ARKit shape columns, as named in the header (PascalCase)
  std::vector<double> seconds;      // per tracked row, from its timecode, the first at 0
  Eigen::MatrixXd weights;          // tracked rows by shapes, 0..1
  int lost = 0;                     // tracking-lost rows skipped
  double timecode_fps = 60;         // the timecode's frame rate, as read off its frame numbers
};

// Throws Error naming the file and the row for what is not a take.
LiveLinkTake read_livelink_take(const std::filesystem::path& path);

// The face kit's expression shapes an ARKit shape moves (ARKit's own spelling,
// camelCase with _L/_R: EyeBlinkLeft -> eyeBlink_L; BrowInnerUp and CheekPuff -> both
// sides); empty for a shape the kit lacks (TongueOut).
std::vector<std::string> kit_shapes_of(const std::string& arkit);

// ARKit's 52 blendshapes in Apple's order, as Live Link Face's header names them
// (PascalCase: EyeBlinkLeft ... TongueOut). ARKit's own spelling lowers the first letter.
const std::vector<std::string>& arkit_shape_names();

}  // namespace facerig
