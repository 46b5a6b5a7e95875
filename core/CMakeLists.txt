# facerig_core: algorithms and file formats. Never links GL, GLFW or ImGui.
add_library(facerig_core STATIC
  error.cpp
  strings.cpp
  stats.cpp
  parallel.cpp
  mesh.cpp
  geom/closest.cpp
  geom/kdtree.cpp
  geom/biharmonic.cpp
  io/file_util.cpp
  io/json.cpp
  io/mesh_io.cpp
  io/ply.cpp
  io/obj.cpp
  io/gltf.cpp
  io/layout.cpp
  io/landmarks.cpp
  io/session.cpp
  io/image.cpp
  io/livelink.cpp
  face/face_model.cpp
  face/default_layout.cpp
  register/fit_base.cpp
  align/rigid.cpp
  align/global_fit.cpp
  register/template_fit.cpp
  register/session_register.cpp
  model/smo.cpp
  model/regressor.cpp
  model/prior.cpp
  model/rig.cpp
  model/posing.cpp
  model/rig_export.cpp
  model/arkit.cpp
  search/search.cpp
  eval/evaluate.cpp
  report/svg.cpp
  report/info.cpp
  synth/expressions.cpp
  synth/scanner.cpp
  synth/synth.cpp
  capture/camera_rig.cpp
  capture/marker_images.cpp
  capture/detect_markers.cpp
  capture/markers_from_images.cpp
  capture/calibrate.cpp
  capture/bundle_adjust.cpp
  pipeline/build_rig.cpp
)
target_include_directories(facerig_core PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(facerig_core PRIVATE FACERIG_SOURCE_ASSET_DIR="${FACERIG_ASSET_DIR}")
target_link_libraries(facerig_core
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE facerig_warnings facerig::libsvm facerig::opencv facerig::tinygltf facerig::openmesh nanoflann::nanoflann)
