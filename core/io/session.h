// Capture sessions, marker layouts and marker files, exactly as docs/capture-format.md
// (format version 1). Everything is converted to millimetres on the way in.
#pragma once
#include <Eigen/Core>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace facerig {

inline constexpr int kSessionFormatVersion = 1;
inline constexpr int kLayoutFormatVersion = 1;

// ===== layout

enum class MarkerRole { Candidate, Reference, Dense };
const char* to_string(MarkerRole role);

struct LayoutMarker {
  std::string name;
  MarkerRole role = MarkerRole::Dense;
  std::string group;  // candidates only
};

struct MarkerGroup {
  std::string name;
  std::vector<int> markers;               // indices into Layout::markers
  std::vector<std::string> action_units;  // FACS labels, display only
};

struct Layout {
  std::vector<LayoutMarker> markers;
  std::vector<MarkerGroup> groups;

  int index_of(const std::string& name) const;  // -1 when absent
  int group_index(const std::string& name) const;
  std::vector<int> with_role(MarkerRole role) const;
};

Layout read_layout(const std::filesystem::path& path);
void write_layout(const std::filesystem::path& path, const Layout& layout);
// The same from and to text (a layout inside another file); file names the source in errors.
Layout parse_layout(const std::string& text, const std::string& file);
std::string layout_json(const Layout& layout);
// Throws Error(file) unless every candidate is in exactly one group, names are unique and
// there are at least 3 reference markers.
void validate_layout(const Layout& layout, const std::string& file);

// ===== marker files

// One frame of marker positions in layout order. P: #markers by 3 (mm); seen[i] = 0 where
// marker i was not observed (its row of P is NaN).
struct MarkerFrame {
  MatX3 P;
  std::vector<uint8_t> seen;
  int count_seen() const;
  static MarkerFrame unseen(int n);
};

// to_mm: factor from the file's units to mm.
MarkerFrame read_markers(const std::filesystem::path& path, const Layout& layout, double to_mm = 1.0);
// from_mm: factor from mm to the file's units. Unseen markers are written with empty fields.
void write_markers(const std::filesystem::path& path, const Layout& layout, const MarkerFrame& frame, double from_mm = 1.0);

// ===== session

using Rigid = Eigen::Matrix<double, 3, 4, Eigen::RowMajor>;  // [R | T], scanner = R·base + T

struct Frame {
  std::string scan, markers, label, truth;          // paths relative to the session folder
  std::optional<Rigid> rigid;                       // T in mm once read
  nlohmann::json extra = nlohmann::json::object();  // unknown keys, kept on write
};

struct Sequence {
  std::string name;
  std::vector<Frame> frames;
  nlohmann::json extra = nlohmann::json::object();
};

struct Session {
  std::filesystem::path dir;  // the session folder
  std::string units = "mm";   // units of the files on disk
  std::string subject;
  std::string layout_file = "layout.json";
  std::string base_mesh = "base.ply";
  std::string base_markers = "base_markers.csv";
  std::vector<Sequence> sequences;
  Layout layout;
  nlohmann::json extra = nlohmann::json::object();

  double to_mm() const;  // factor from `units` to mm
  std::filesystem::path path(const std::string& relative) const { return dir / relative; }
  int sequence_index(const std::string& name) const;  // -1 when absent
  size_t frame_count() const;
};

// path: the session folder or its session.json. Reads and checks session.json and the
// layout, checks that every referenced file exists inside the folder. Frame data is loaded
// on demand with the functions below.
Session read_session(const std::filesystem::path& path);
// Writes session.json (atomically) and the layout. Rigid translations are written in
// the session's units.
void write_session(const Session& session);

double units_to_mm(const std::string& units, const std::string& file = "", const std::string& field = "units");

Mesh load_base_mesh(const Session& s);
MarkerFrame load_base_markers(const Session& s);
Mesh load_scan(const Session& s, const Frame& f);
MarkerFrame load_markers(const Session& s, const Frame& f);
Mesh load_truth(const Session& s, const Frame& f);  // throws when the frame has no truth

}  // namespace facerig
