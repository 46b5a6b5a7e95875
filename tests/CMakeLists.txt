include(GoogleTest)

set(FACERIG_TEST_SOURCES
  test_mesh_io.cpp
  test_session_io.cpp
  test_assets.cpp
  test_gui.cpp
  test_synth.cpp
  test_render.cpp
  test_align.cpp
  test_register.cpp
  test_model.cpp
  test_fit_base.cpp
  test_cli_model.cpp
  test_camera_rig.cpp
  test_capture.cpp
  test_prior.cpp
  test_performance.cpp
)
set(FACERIG_TEST_CORE facerig_core)
set(FACERIG_TEST_UI facerig_ui)
if(FACERIG_SANITIZE AND NOT FACERIG_FUZZ)
  # The sanitized half of the test command (scripts/run-sanitized-tests.sh) runs the
  # suites of these files only, which link facerig_core_base alone and need neither the
  # editor nor the facerig program: the sanitized build compiles nothing else.
  set(FACERIG_TEST_SOURCES test_mesh_io.cpp test_session_io.cpp test_align.cpp test_model.cpp test_camera_rig.cpp test_prior.cpp
                           test_performance.cpp)
  set(FACERIG_TEST_CORE facerig_core_base)
  set(FACERIG_TEST_UI "")
endif()
add_executable(facerig_tests ${FACERIG_TEST_SOURCES})
if(FACERIG_SANITIZE AND NOT FACERIG_FUZZ)
  # Two batches instead of one: the sanitized build's last step runs on both cores.
  set_target_properties(facerig_tests PROPERTIES UNITY_BUILD_BATCH_SIZE 4)
endif()
target_link_libraries(facerig_tests PRIVATE ${FACERIG_TEST_CORE} ${FACERIG_TEST_UI} facerig_warnings facerig::opencv facerig::libdeflate GTest::gtest GTest::gtest_main)
target_include_directories(facerig_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(facerig_tests PRIVATE
  FACERIG_TEST_ASSET_DIR="${FACERIG_ASSET_DIR}"
  FACERIG_TEST_EXE="$<TARGET_FILE:facerig>"
  FACERIG_TEST_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/golden"
  FACERIG_TEST_SHADER_DIR="${FACERIG_SHADER_DIR}"
  FACERIG_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}/render_out"
  FACERIG_TEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(FACERIG_TEST_UI)
  add_dependencies(facerig_tests facerig)
endif()
gtest_discover_tests(facerig_tests DISCOVERY_TIMEOUT 60)

# The command line, end to end.
add_test(NAME cli.help COMMAND facerig --help)
set_tests_properties(cli.help PROPERTIES PASS_REGULAR_EXPRESSION "verbs:.*info.*make-sample")
add_test(NAME cli.version COMMAND facerig --version)
set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "^facerig ${PROJECT_VERSION}\n$")
add_test(NAME cli.info_layout COMMAND facerig info ${FACERIG_ASSET_DIR}/layout.json)
set_tests_properties(cli.info_layout PROPERTIES PASS_REGULAR_EXPRESSION "29 candidates in 9 groups, 3 reference, 171 dense")
add_test(NAME cli.info_face COMMAND facerig info ${FACERIG_ASSET_DIR}/ict-face/face.glb)
set_tests_properties(cli.info_face PROPERTIES PASS_REGULAR_EXPRESSION "vertices:  11248.*triangles: 22288.*morph targets: 153")
add_test(NAME cli.info_missing_file COMMAND facerig info /nonexistent/scan.ply)
set_tests_properties(cli.info_missing_file PROPERTIES WILL_FAIL TRUE)
# The own take's prior completes what --only leaves out: without --only it is refused, named.
add_test(NAME cli.evaluate_own_take_prior_needs_only COMMAND facerig evaluate model.facerig session --sequences a --own-take-prior)
set_tests_properties(cli.evaluate_own_take_prior_needs_only PROPERTIES PASS_REGULAR_EXPRESSION "--own-take-prior: completes what --only leaves out")
add_test(NAME cli.unknown_verb COMMAND facerig frobnicate)
set_tests_properties(cli.unknown_verb PROPERTIES WILL_FAIL TRUE)


# A new person from the real MeshMonk scan, end to end: fit-base writes a session that info reads.
add_test(NAME cli.fit_base_meshmonk COMMAND sh -c "rm -rf fit_base_out && $<TARGET_FILE:facerig> fit-base ${CMAKE_CURRENT_SOURCE_DIR}/data/meshmonk/DemoFace_10K.obj --landmarks ${CMAKE_CURRENT_SOURCE_DIR}/data/meshmonk/DemoFaceLandmarks.csv --out fit_base_out && $<TARGET_FILE:facerig> info fit_base_out")
set_tests_properties(cli.fit_base_meshmonk PROPERTIES PASS_REGULAR_EXPRESSION "base: +9409 vertices.*sequences: 0")
add_test(NAME cli.fit_base_bad_landmarks COMMAND facerig fit-base ${CMAKE_CURRENT_SOURCE_DIR}/data/meshmonk/DemoFace_10K.obj --landmarks ${CMAKE_CURRENT_SOURCE_DIR}/data/meshmonk/LICENSE --out never_written)
set_tests_properties(cli.fit_base_bad_landmarks PROPERTIES WILL_FAIL TRUE)

# Fuzz targets for every reader: replayed over the seed corpus on every test run (any
# compiler), and with FACERIG_FUZZ=ON (clang) also built as libFuzzer binaries
# fuzz_TARGET: `build/tests/fuzz_ply tests/fuzz/corpus/ply -max_total_time=600`.
add_library(facerig_fuzz_targets STATIC fuzz/targets.cpp)
target_link_libraries(facerig_fuzz_targets PUBLIC facerig_core_base PRIVATE facerig_warnings facerig::libdeflate)
target_include_directories(facerig_fuzz_targets PUBLIC ${PROJECT_SOURCE_DIR})
add_executable(facerig_fuzz_replay fuzz/replay_main.cpp)
target_link_libraries(facerig_fuzz_replay PRIVATE facerig_fuzz_targets facerig_warnings)
set(FACERIG_FUZZ_TARGETS ply obj glb gltf markers layout session model poses png)
foreach(t ${FACERIG_FUZZ_TARGETS})
  add_test(NAME fuzz.replay_${t} COMMAND facerig_fuzz_replay ${t} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/${t})
  set_tests_properties(fuzz.replay_${t} PROPERTIES PASS_REGULAR_EXPRESSION " 0 findings")
  if(FACERIG_FUZZ)
    add_executable(fuzz_${t} fuzz/fuzz_main.cpp)
    target_compile_definitions(fuzz_${t} PRIVATE FACERIG_FUZZ_TARGET="${t}")
    target_link_libraries(fuzz_${t} PRIVATE facerig_fuzz_targets)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  endif()
endforeach()

# install() puts the program where its asset and shader search finds them: a prefix of its
# own, without the source tree's environment, renders the sample face.
add_test(NAME cli.install
         COMMAND sh -c "rm -rf install-test && ${CMAKE_COMMAND} --install ${PROJECT_BINARY_DIR} --prefix install-test >/dev/null && test -f install-test/share/facerig/assets/ict-face/face.json && test -f install-test/share/facerig/shaders/mesh.vert && test -f install-test/share/facerig/blender/facerig_rig.py && install-test/bin/facerig render --out install-test/face.png --size 64x64"
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(cli.install PROPERTIES PASS_REGULAR_EXPRESSION "wrote .*face.png")
