# Two layers, so that a build can compile only what it links (the sanitized tests link
# the first alone):
#   facerig_core_base  file formats, geometry, the face and rig models, training, the
#                      control search, evaluation, synthesis, camera rigs and marker naming
#   facerig_core       + registration, fit-base, calibration, markers from images and the
#                      one-command pipeline
# Neither ever links GL, GLFW or ImGui.
add_library(facerig_core_base STATIC
  error.cpp
  strings.cpp
  stats.cpp
  parallel.cpp
  memory.cpp
  mesh.cpp
  geom/closest.cpp
  geom/kdtree.cpp
  geom/biharmonic.cpp
  geom/openmesh.cpp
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
  io/png.cpp
  io/livelink.cpp
  face/face_model.cpp
  face/default_layout.cpp
  align/rigid.cpp
  align/global_fit.cpp
  register/registered.cpp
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
  synth/expressions.cpp
  synth/scanner.cpp
  synth/synth.cpp
  capture/camera_rig.cpp
  capture/marker_images.cpp
  capture/detect_markers.cpp
  capture/checkerboard.cpp
  capture/sensor_noise.cpp
  capture/bundle_adjust.cpp
)
add_library(facerig_core STATIC
  register/fit_base.cpp
  register/template_fit.cpp
  register/session_register.cpp
  report/info.cpp
  capture/markers_from_images.cpp
  capture/calibrate.cpp
  pipeline/build_rig.cpp
)
foreach(lib facerig_core_base facerig_core)
  target_include_directories(${lib} PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${lib} PRIVATE FACERIG_SOURCE_ASSET_DIR="${FACERIG_ASSET_DIR}")
  target_link_libraries(${lib}
    PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads
    PRIVATE facerig_warnings facerig::libdeflate facerig::libsvm facerig::opencv facerig::tinygltf facerig::openmesh nanoflann::nanoflann)
endforeach()
target_link_libraries(facerig_core PUBLIC facerig_core_base)
