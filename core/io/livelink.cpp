#include "core/io/livelink.h"

#include <cctype>
#include <sstream>

#include "core/error.h"
#include "core/io/mesh_io.h"
#include "core/strings.h"

namespace facerig {

namespace {

std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  for (std::string x; std::getline(ss, x, ',');) f.push_back(trim(x));
  if (!line.empty() && line.back() == ',') f.push_back("");
  return f;
}

// HH:MM:SS:FF.fff: the whole seconds since midnight and the frame FF (with its fraction).
bool parse_timecode(const std::string& t, int& whole, double& ff) {
  int h, m, s;
  std::string rest = t;
  for (char& c : rest)
    if (c == ':') c = ' ';
  std::istringstream in(rest);
  in.imbue(std::locale::classic());
  if (!(in >> h >> m >> s >> ff) || h < 0 || m < 0 || m > 59 || s < 0 || s > 60 || ff < 0 || ff >= 61) return false;
  whole = h * 3600 + m * 60 + s;
  return true;
}

// The timecode's frame rate: the smallest common rate above every frame number the take
// shows, once it spans two whole seconds (then every frame number of its rate has come
// by); 60, Live Link Face's own, for a shorter take or frames up to 60.
double timecode_rate(double max_frame, int seconds_spanned) {
  if (seconds_spanned < 2) return 60;
  for (double r : {24.0, 25.0, 30.0, 48.0, 50.0})
    if (max_frame < r) return r;
  return 60;
}

}  // namespace

LiveLinkTake read_livelink_take(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::istringstream in(read_text_file(path));
  std::string line;
  if (!std::getline(in, line)) throw Error(file, "header", "empty file: not a Live Link Face take");
  const std::vector<std::string> head = split_fields(line);
  if (head.size() < 3 || head[0] != "Timecode" || head[1] != "BlendShapeCount")
    throw Error(file, "header", "not a Live Link Face take (its header starts with Timecode,BlendShapeCount)");
  LiveLinkTake take;
  std::vector<int> column;
  for (size_t c = 2; c < head.size(); ++c) {
    const std::string& n = head[c];
    if (n.empty() || n.rfind("Head", 0) == 0 || n.rfind("LeftEye", 0) == 0 || n.rfind("RightEye", 0) == 0) continue;  // rotations
    take.shapes.push_back(n);
    column.push_back(static_cast<int>(c));
  }
  if (take.shapes.empty()) throw Error(file, "header", "no blendshape columns");
  std::vector<std::vector<double>> rows;
  std::vector<std::pair<int, double>> stamps;  // per tracked row: whole seconds, frame
  double max_frame = 0;
  int first_second = -1, last_second = 0;
  for (int row = 2; std::getline(in, line); ++row) {
    if (trim(line).empty()) continue;
    const std::vector<std::string> f = split_fields(line);
    const std::string where = "row " + std::to_string(row);
    int whole = 0;
    double ff = 0;
    if (!parse_timecode(f[0], whole, ff)) throw Error(file, where, "timecode '" + f[0] + "' is not HH:MM:SS:FF.fff");
    if (first_second < 0) first_second = whole;
    if (whole < first_second) whole += 24 * 3600;  // the take went past midnight
    max_frame = std::max(max_frame, ff);
    last_second = std::max(last_second, whole);
    if (f.size() <= 2) {  // `<timecode>,0`: the face was not tracked
      ++take.lost;
      continue;
    }
    if (f.size() < head.size() - 1)
      throw Error(file, where, std::to_string(f.size()) + " fields where the header has " + std::to_string(head.size()));
    std::vector<double> w(column.size());
    for (size_t k = 0; k < column.size(); ++k)
      if (!parse_double(f[column[k]], w[k]) || !std::isfinite(w[k]))
        throw Error(file, where, "'" + f[column[k]] + "' is not a number (" + take.shapes[k] + ")");
    stamps.emplace_back(whole, ff);
    rows.push_back(std::move(w));
  }
  if (rows.empty()) throw Error(file, "rows", "no tracked row (" + std::to_string(take.lost) + " tracking-lost)");
  take.timecode_fps = timecode_rate(max_frame, last_second - first_second);
  for (const auto& [whole, ff] : stamps)
    take.seconds.push_back(whole - stamps.front().first + (ff - stamps.front().second) / take.timecode_fps);
  take.weights.resize(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(column.size()));
  for (size_t r = 0; r < rows.size(); ++r)
    for (size_t k = 0; k < column.size(); ++k) take.weights(r, k) = rows[r][k];
  return take;
}

std::vector<std::string> kit_shapes_of(const std::string& arkit) {
  if (arkit.empty() || arkit == "TongueOut") return {};
  if (arkit == "BrowInnerUp") return {"browInnerUp_L", "browInnerUp_R"};
  if (arkit == "CheekPuff") return {"cheekPuff_L", "cheekPuff_R"};
  std::string n = arkit;
  n[0] = static_cast<char>(std::tolower(static_cast<unsigned char>(n[0])));
  for (const auto& [side, tag] : {std::pair<std::string, std::string>{"Left", "_L"}, {"Right", "_R"}})
    if (n.size() > side.size() && n.compare(n.size() - side.size(), side.size(), side) == 0) {
      // jawLeft, mouthLeft and mouthRight name a direction, not a side of the face.
      if (n == "jawLeft" || n == "jawRight" || n == "mouthLeft" || n == "mouthRight") return {n};
      return {n.substr(0, n.size() - side.size()) + tag};
    }
  return {n};
}

const std::vector<std::string>& arkit_shape_names() {
  static const std::vector<std::string> names = {
      "EyeBlinkLeft",      "EyeLookDownLeft",    "EyeLookInLeft",       "EyeLookOutLeft",   "EyeLookUpLeft",     "EyeSquintLeft",
      "EyeWideLeft",       "EyeBlinkRight",      "EyeLookDownRight",    "EyeLookInRight",   "EyeLookOutRight",   "EyeLookUpRight",
      "EyeSquintRight",    "EyeWideRight",       "JawForward",          "JawRight",         "JawLeft",           "JawOpen",
      "MouthClose",        "MouthFunnel",        "MouthPucker",         "MouthRight",       "MouthLeft",         "MouthSmileLeft",
      "MouthSmileRight",   "MouthFrownLeft",     "MouthFrownRight",     "MouthDimpleLeft",  "MouthDimpleRight",  "MouthStretchLeft",
      "MouthStretchRight", "MouthRollLower",     "MouthRollUpper",      "MouthShrugLower",  "MouthShrugUpper",   "MouthPressLeft",
      "MouthPressRight",   "MouthLowerDownLeft", "MouthLowerDownRight", "MouthUpperUpLeft", "MouthUpperUpRight", "BrowDownLeft",
      "BrowDownRight",     "BrowInnerUp",        "BrowOuterUpLeft",     "BrowOuterUpRight", "CheekPuff",         "CheekSquintLeft",
      "CheekSquintRight",  "NoseSneerLeft",      "NoseSneerRight",      "TongueOut"};
  return names;
}

}  // namespace facerig
