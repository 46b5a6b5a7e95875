#include "tests/fuzz/targets.h"

#include <unistd.h>

#include <fstream>
#include <memory>
#include <stdexcept>

#include "core/error.h"
#include "core/io/image.h"
#include "core/io/mesh_io.h"
#include "core/io/session.h"
#include "core/model/posing.h"
#include "core/model/rig.h"
#include "tests/png_files.h"
#include "tests/test_mesh.h"

namespace facerig::fuzz {
namespace fs = std::filesystem;

namespace {

// A small layout: three references, two groups of two candidates, four dense markers.
Layout tiny_layout() {
  Layout L;
  for (const char* r : {"ref_a", "ref_b", "ref_c"}) L.markers.push_back({r, MarkerRole::Reference, ""});
  for (int g = 0; g < 2; ++g) {
    MarkerGroup mg{"group_" + std::to_string(g), {}, {}};
    for (int k = 0; k < 2; ++k) {
      mg.markers.push_back(static_cast<int>(L.markers.size()));
      L.markers.push_back({mg.name + "_" + std::to_string(k), MarkerRole::Candidate, mg.name});
    }
    L.groups.push_back(mg);
  }
  for (int k = 0; k < 4; ++k) L.markers.push_back({"dense_" + std::to_string(k), MarkerRole::Dense, ""});
  return L;
}

Mesh tiny_grid() { return test::grid_mesh(5, 10.0); }

// A tiny trained model (linear, on made-up displacements) for the pose files.
const RigModel& tiny_model() {
  static const std::unique_ptr<RigModel> m = [] {
    auto r = std::make_unique<RigModel>();
    r->base = tiny_grid();
    r->layout = tiny_layout();
    const int nm = static_cast<int>(r->layout.markers.size());
    r->base_markers = MarkerFrame::unseen(nm);
    for (int i = 0; i < nm; ++i) {
      r->base_markers.P.row(i) = r->base.V.row((i * 3) % r->base.num_vertices());
      r->base_markers.seen[i] = 1;
    }
    r->controls = {3, 4, 5, 6};
    Eigen::MatrixXd X(12, 12), Y(12, 3 * r->base.num_vertices());
    for (int i = 0; i < X.rows(); ++i) {
      for (int c = 0; c < X.cols(); ++c) X(i, c) = std::sin(1.3 * i + 0.7 * c);
      for (int c = 0; c < Y.cols(); ++c) Y(i, c) = std::cos(0.9 * i + 0.1 * c);
    }
    r->train_inputs = X;
    r->regressor = make_regressor(Method::Linear);
    r->regressor->fit(X, Y);
    r->prepare_posing();
    return r;
  }();
  return *m;
}

// The process's own scratch folder, removed when the process ends (a replay over the corpus
// runs once per ctest target, and /tmp should not keep one folder per run).
struct Scratch {
  fs::path path = fs::temp_directory_path() / ("facerig_fuzz_" + std::to_string(::getpid()));
  Scratch() { fs::create_directories(path); }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  Scratch(const Scratch&) = delete;
  Scratch& operator=(const Scratch&) = delete;
};

const fs::path& scratch() {
  static const Scratch d;
  return d.path;
}

fs::path put(const std::string& name, const uint8_t* data, size_t size) {
  fs::path p = scratch() / name;
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return p;
}

// Small PNGs: 8-bit RGBA, 16-bit grey and grey with alpha, each with every row filter.
void write_png_seeds(const fs::path& dir) {
  for (const test::PngSpec& p : {test::PngSpec{6, 5, 8, 6, 40, 0}, test::PngSpec{4, 6, 16, 0, 40, 0}, test::PngSpec{5, 5, 16, 4, 64, 0}}) {
    std::vector<uint16_t> v(size_t(p.width) * size_t(p.height) * size_t(test::png_channels(p.colour)));
    for (size_t k = 0; k < v.size(); ++k) v[k] = static_cast<uint16_t>((k * 2654435761u) >> (p.depth == 16 ? 8 : 16));
    std::ofstream(dir / ("depth" + std::to_string(p.depth) + "_colour" + std::to_string(p.colour) + ".png"), std::ios::binary)
        << test::png_file(p, v);
  }
}

}  // namespace

const std::vector<std::string>& target_names() {
  static const std::vector<std::string> n = {"ply", "obj", "glb", "gltf", "markers", "layout", "session", "model", "poses", "png"};
  return n;
}

void run_target(const std::string& t, const uint8_t* data, size_t size) {
  try {
    if (t == "ply" || t == "obj" || t == "glb" || t == "gltf") {
      read_mesh(put("input." + t, data, size));
    } else if (t == "markers") {
      read_markers(put("input.csv", data, size), tiny_layout());
    } else if (t == "layout") {
      read_layout(put("layout.json", data, size));
    } else if (t == "session") {
      fs::create_directories(scratch() / "session");
      std::ofstream(scratch() / "session" / "session.json", std::ios::binary | std::ios::trunc)
          .write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
      read_session(scratch() / "session");
    } else if (t == "model") {
      load_model(put("input.facerig", data, size));
    } else if (t == "png") {
      read_image(put("input.png", data, size));
    } else if (t == "poses") {
      load_pose_document(put("poses.json", data, size), tiny_model());
    } else {
      throw std::invalid_argument("unknown fuzz target '" + t + "'");
    }
  } catch (const Error&) {
    // a refusal with a message: what a reader should do with a bad file
  } catch (const std::invalid_argument&) { throw; } catch (const std::exception& e) {
    throw std::runtime_error("finding: " + t + " reader failed with a non-facerig exception: " + e.what());
  }
}

void write_seeds(const fs::path& dir) {
  auto sub = [&](const std::string& t) {
    fs::create_directories(dir / t);
    return dir / t;
  };
  const Mesh g = tiny_grid();
  Mesh gt = g;
  gt.targets.push_back({"lift", Eigen::MatrixXd::Constant(g.V.rows(), 3, 0.25)});
  MeshWriteOptions ascii;
  ascii.binary = false;
  write_mesh(sub("ply") / "binary.ply", g);
  write_mesh(sub("ply") / "ascii.ply", g, ascii);
  write_mesh(sub("obj") / "grid.obj", g);
  write_mesh(sub("glb") / "grid_targets.glb", gt);
  const Layout L = tiny_layout();
  write_layout(sub("layout") / "layout.json", L);
  MarkerFrame mk = tiny_model().base_markers;
  mk.seen[4] = 0;
  mk.P.row(4).setConstant(std::nan(""));
  write_markers(sub("markers") / "frame.csv", L, mk);
  save_model(sub("model") / "tiny.facerig", tiny_model());
  PoseDocument doc;
  doc.controls = control_names(tiny_model());
  doc.current = Eigen::VectorXd::Constant(12, 0.5);
  doc.poses.push_back({"half", Eigen::VectorXd::Constant(12, 0.25)});
  doc.keys = {{0.0, Eigen::VectorXd::Zero(12)}, {2.0, Eigen::VectorXd::Constant(12, 1.0)}};
  save_pose_document(sub("poses") / "poses.json", doc);
  Session s;
  s.dir = scratch() / "seed_session";
  fs::create_directories(s.dir);
  s.units = "mm";
  s.layout = L;
  Sequence q;
  q.name = "take1";
  Frame f;
  f.scan = "take1/0000.ply";
  f.markers = "take1/0000.csv";
  f.label = "neutral";
  q.frames.push_back(f);
  s.sequences.push_back(q);
  write_session(s);
  fs::copy_file(s.dir / "session.json", sub("session") / "session.json", fs::copy_options::overwrite_existing);
  write_png_seeds(sub("png"));
}

}  // namespace facerig::fuzz
