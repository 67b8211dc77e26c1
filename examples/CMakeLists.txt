find_package(CLI11 CONFIG REQUIRED)

# The command-line tool: strings the library's stages together.

# The viewer's page template and the three.js modules it embeds, compiled into the tool.
set(_pp_viewer_inputs ${PROJECT_SOURCE_DIR}/viewer/viewer.html ${PROJECT_SOURCE_DIR}/third_party/three/three.core.js
                      ${PROJECT_SOURCE_DIR}/third_party/three/three.module.js ${PROJECT_SOURCE_DIR}/third_party/three/OrbitControls.js)
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/viewer_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/viewer_assets.cpp -DTEMPLATE=${PROJECT_SOURCE_DIR}/viewer/viewer.html
          -DCORE=${PROJECT_SOURCE_DIR}/third_party/three/three.core.js -DMODULE=${PROJECT_SOURCE_DIR}/third_party/three/three.module.js
          -DORBIT=${PROJECT_SOURCE_DIR}/third_party/three/OrbitControls.js -P ${PROJECT_SOURCE_DIR}/cmake/EmbedViewer.cmake
  DEPENDS ${_pp_viewer_inputs} ${PROJECT_SOURCE_DIR}/cmake/EmbedViewer.cmake
  COMMENT "Embedding the viewer page and three.js")

add_executable(probeplace_cli probeplace/main.cpp probeplace/run.cpp probeplace/bake.cpp probeplace/view.cpp
                              ${CMAKE_CURRENT_BINARY_DIR}/viewer_assets.cpp)
set_target_properties(probeplace_cli PROPERTIES OUTPUT_NAME probeplace)
target_link_libraries(probeplace_cli PRIVATE probeplace::knn probeplace::refit probeplace::io probeplace_vdb_compiled probeplace::bake
                                             CLI11::CLI11 probeplace::pictures)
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
