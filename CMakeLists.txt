cmake_minimum_required(VERSION 3.25)
project(facerig VERSION 0.1.0 LANGUAGES C CXX)

if(CMAKE_SOURCE_DIR STREQUAL CMAKE_BINARY_DIR)
  message(FATAL_ERROR "facerig: in-source builds are refused; use `make` or `cmake -B build`.")
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(FACERIG_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(FACERIG_BUILD_BENCH "Build the benchmarks in bench/" ${PROJECT_IS_TOP_LEVEL})
option(FACERIG_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(FACERIG_FUZZ "Build libFuzzer targets for every reader (clang; implies the sanitizers)" OFF)
# Batches of sources compiled as one: Eigen, OpenCV and nlohmann::json are parsed once a
# batch instead of once a file (the core builds in 57 % of the CPU time on 2 cores). A
# change to one file recompiles its batch: -DFACERIG_UNITY_BUILD=OFF while iterating.
option(FACERIG_UNITY_BUILD "Compile each target's sources in batches of 8" ON)
if(FACERIG_UNITY_BUILD)
  set(CMAKE_UNITY_BUILD ON)
  set(CMAKE_UNITY_BUILD_BATCH_SIZE 8)
endif()

if(FACERIG_SANITIZE OR FACERIG_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(FACERIG_SANITIZE AND NOT FACERIG_FUZZ)
  # After the build type's -O3: half the compile time under the sanitizers (Eigen), and
  # the sanitized tests are few. Of UBSan's checks, the three on every pointer (null,
  # alignment, pointer overflow) are left to AddressSanitizer, which reports a null or
  # stray access itself: they cost 45 % of this build's compile time in Eigen's code (the
  # model sources' batch: 156 -> 86 s). The fuzz build keeps every check.
  add_compile_options(-O1 -fno-sanitize=alignment,null,pointer-overflow)
endif()
if(FACERIG_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "facerig: FACERIG_FUZZ needs clang (cmake -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Warnings for our own targets only; library headers come in as SYSTEM.
add_library(facerig_warnings INTERFACE)
target_compile_options(facerig_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-unused-parameter
  -Wno-restrict)  # GCC 12 false positives in std::string concatenation (GCC bug 105329)
if(FACERIG_UNITY_BUILD)
  # A batch includes its .cpp files, and GCC then takes their anonymous namespaces for a
  # header's: a warning about every fixture and pimpl that only a unity build sees.
  target_compile_options(facerig_warnings INTERFACE -Wno-subobject-linkage)
endif()

set(FACERIG_ASSET_DIR "${CMAKE_CURRENT_SOURCE_DIR}/assets")
set(FACERIG_SHADER_DIR "${CMAKE_CURRENT_SOURCE_DIR}/shaders")

add_subdirectory(third_party)
add_subdirectory(core)
add_subdirectory(ui)
add_subdirectory(app)

# `cmake --install build --prefix P`: P/bin/facerig finds P/share/facerig/{assets,shaders}
# (the search path of find_asset_dir and find_shader_dir); the Blender add-on and the
# file-format documents go beside them.
include(GNUInstallDirs)
install(TARGETS facerig RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY assets/ DESTINATION ${CMAKE_INSTALL_DATADIR}/facerig/assets)
install(DIRECTORY shaders/ DESTINATION ${CMAKE_INSTALL_DATADIR}/facerig/shaders)
install(FILES tools/blender/facerig_rig.py DESTINATION ${CMAKE_INSTALL_DATADIR}/facerig/blender)
install(FILES docs/capture-format.md docs/landmarks.md docs/rig-format.md DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/facerig)

if(FACERIG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FACERIG_BUILD_BENCH)
  add_subdirectory(bench)
endif()
