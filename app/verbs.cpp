// The verb table: each verb parses its options and calls core/ (or ui/ for the editor).
#include <cstdio>

#include "app/cli.h"
#include "core/error.h"
#include "core/face/face_model.h"
#include "core/io/info.h"
#include "ui/editor.h"

namespace facerig::cli {

namespace {

int run_info(const Args& a) {
  a.allow_only({});
  if (a.positional().empty()) throw Error("", "FILE", "name at least one file (see 'facerig info --help')");
  for (const auto& p : a.positional()) std::printf("%s", describe_file(p).c_str());
  return 0;
}

int run_make_sample(const Args& a) {
  a.allow_only({"ict", "out", "identity-modes"});
  if (!a.has("ict")) throw Error("", "--ict", "required: the ICT-FaceKit folder (face_expressions.glb, ...)");
  SampleAssetOptions o;
  o.identity_modes = static_cast<int>(a.get_int("identity-modes", o.identity_modes));
  build_sample_assets(a.get("ict"), a.get("out", "assets"), o, [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); });
  return 0;
}

int run_edit(const Args& a) {
  a.allow_only({"size", "screenshot", "frames"});
  ui::EditorOptions o;
  if (!a.positional().empty()) o.model_path = a.positional()[0];
  if (a.has("size") && std::sscanf(a.get("size").c_str(), "%dx%d", &o.width, &o.height) != 2)
    throw Error("", "--size", "expected WIDTHxHEIGHT, e.g. 1280x800");
  o.screenshot = a.get("screenshot");
  o.max_frames = static_cast<int>(a.get_int("frames", 0));
  return ui::run_editor(o);
}

}  // namespace

const std::vector<Verb>& verbs() {
  static const std::vector<Verb> table = {
      {"edit", "open the editor (default: the bundled sample person)",
       "usage: facerig edit [MODEL] [--size WxH] [--screenshot FILE.png --frames N]\n\n"
       "Opens the face editor window. Without MODEL it shows the bundled sample person\n"
       "(assets/ict-face). Drag with the left mouse button to orbit, right to pan, wheel to zoom.\n\n"
       "  --size WxH          window size in pixels (default 1280x800)\n"
       "  --screenshot FILE   save the window as PNG after --frames frames, then quit (tests, docs)\n"
       "  --frames N          frames to draw before quitting (default: run until closed)\n",
       run_edit, {}},
      {"info", "summarise a mesh, point cloud, capture session or layout file",
       "usage: facerig info FILE...\n\n"
       "Prints what each file holds: for meshes and point clouds (PLY, OBJ, GLB/glTF) the counts,\n"
       "topology (components, boundary loops), normals, morph targets and bounding box; for a\n"
       "capture session (its folder or session.json) the units, layout, base mesh, sequences,\n"
       "frames, labels and missing markers; for a layout.json its groups and action units.\n",
       run_info, {}},
      {"make-sample", "rebuild assets/ from the original ICT-FaceKit files",
       "usage: facerig make-sample --ict DIR [--out assets] [--identity-modes 30]\n\n"
       "Converts the ICT-FaceKit GLBs (centimetres) into the shipped sample face in mm:\n"
       "assets/ict-face/face.glb (neutral head, 53 expressions, the first identity modes),\n"
       "face.json (face area, landmarks), the kit's LICENSE and CREDITS.md, and the default\n"
       "marker layout assets/layout.json with its positions assets/sample_markers.csv.\n"
       "The output is the same bytes for the same input.\n\n"
       "  --ict DIR              folder with face_expressions.glb, face_identities.glb, vertex_indices.json\n"
       "  --out DIR              assets folder to write (default: assets)\n"
       "  --identity-modes K     identity modes kept (default 30)\n",
       run_make_sample, {}},
  };
  return table;
}

}  // namespace facerig::cli
