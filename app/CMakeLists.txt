# Thin executables over core/ and ui/.
add_executable(facerig main.cpp cli.cpp verbs.cpp)
target_link_libraries(facerig PRIVATE facerig_core facerig_ui facerig_warnings)
set_target_properties(facerig PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_compile_definitions(facerig PRIVATE FACERIG_VERSION="${PROJECT_VERSION}")
