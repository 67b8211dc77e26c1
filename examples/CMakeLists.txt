find_package(CLI11 CONFIG REQUIRED)

# The command-line tool: strings the library's stages together.
add_executable(probeplace_cli probeplace/main.cpp)
set_target_properties(probeplace_cli PROPERTIES OUTPUT_NAME probeplace)
target_link_libraries(probeplace_cli PRIVATE probeplace::knn probeplace::io probeplace::vdb CLI11::CLI11)
probeplace_own_target(probeplace_cli)

# Compile-time configured tool: one encoding, connectivity and metric fixed at compile time.
add_executable(fixed_configuration fixed_configuration.cpp)
target_link_libraries(fixed_configuration PRIVATE probeplace::core)
probeplace_own_target(fixed_configuration)

install(TARGETS probeplace_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
