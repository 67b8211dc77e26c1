find_package(CLI11 CONFIG REQUIRED)

# The command-line tool: strings the library's stages together.
find_package(PkgConfig REQUIRED)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)  # Debian's libstb: stb_image_write's implementation

add_executable(probeplace_cli probeplace/main.cpp probeplace/run.cpp probeplace/bake.cpp)
set_target_properties(probeplace_cli PROPERTIES OUTPUT_NAME probeplace)
target_link_libraries(probeplace_cli PRIVATE probeplace::knn probeplace::refit probeplace::io probeplace_vdb_compiled probeplace::bake
                                             CLI11::CLI11 PkgConfig::STB)
probeplace_own_target(probeplace_cli)
probeplace_uses_openmesh(probeplace_cli)

# Compile-time configured tool: one encoding, connectivity and metric fixed at compile time.
add_executable(fixed_configuration fixed_configuration.cpp)
target_link_libraries(fixed_configuration PRIVATE probeplace::core)
probeplace_own_target(fixed_configuration)

# Engine integration: loads probes.json with runtime.hpp alone (plus a JSON reader).
add_executable(engine_runtime engine_runtime.cpp)
target_link_libraries(engine_runtime PRIVATE glm::glm nlohmann_json::nlohmann_json)
target_include_directories(engine_runtime PRIVATE ${PROJECT_SOURCE_DIR}/include)
probeplace_own_target(engine_runtime)

install(TARGETS probeplace_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
