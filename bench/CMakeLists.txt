# Benchmarks report numbers; they are not tests (run with `make bench`).
add_executable(facerig_bench bench_io.cpp bench_synth.cpp bench_render.cpp bench_model.cpp bench_register.cpp bench_fit_base.cpp)
target_link_libraries(facerig_bench PRIVATE facerig_core facerig_ui facerig_warnings facerig::libsvm benchmark::benchmark benchmark::benchmark_main)
target_compile_definitions(facerig_bench PRIVATE FACERIG_BENCH_ASSET_DIR="${FACERIG_ASSET_DIR}")
set_target_properties(facerig_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
