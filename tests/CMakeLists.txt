find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

# CGAL is a test-only oracle (GPL): it is never a dependency of the library or the tool.
find_package(CGAL CONFIG QUIET)

function(probeplace_test name label)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  probeplace_own_target(${name})
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
endfunction()

probeplace_test(test_encodings core test_encodings.cpp)
target_link_libraries(test_encodings PRIVATE probeplace::core)
probeplace_test(test_metric core test_metric.cpp)
target_link_libraries(test_metric PRIVATE probeplace::core)
probeplace_test(test_predicates connectivity test_predicates.cpp)
target_link_libraries(test_predicates PRIVATE probeplace::core)
probeplace_test(test_delaunay connectivity test_delaunay.cpp)
target_link_libraries(test_delaunay PRIVATE probeplace::core)
probeplace_test(test_knn connectivity test_knn.cpp)
target_link_libraries(test_knn PRIVATE probeplace::knn)
probeplace_test(test_runtime connectivity test_runtime.cpp)
target_link_libraries(test_runtime PRIVATE probeplace::core)
probeplace_test(test_simplifier simplify test_simplifier.cpp)
target_link_libraries(test_simplifier PRIVATE probeplace::knn)
probeplace_test(test_extending simplify test_extending.cpp)
target_link_libraries(test_extending PRIVATE probeplace::core)
probeplace_test(test_simplify_probe_set simplify test_simplify_probe_set.cpp)
target_link_libraries(test_simplify_probe_set PRIVATE probeplace::knn)
probeplace_test(test_ep_coverage simplify test_ep_coverage.cpp)
target_link_libraries(test_ep_coverage PRIVATE probeplace::knn)
probeplace_test(test_refit simplify test_refit.cpp)
target_link_libraries(test_refit PRIVATE probeplace::refit)
probeplace_test(test_probe_json cli test_probe_json.cpp)
target_link_libraries(test_probe_json PRIVATE probeplace::io)
probeplace_test(test_pictures pictures test_pictures.cpp)
target_link_libraries(test_pictures PRIVATE probeplace::pictures)
probeplace_test(test_sandbox cli test_sandbox.cpp)
target_link_libraries(test_sandbox PRIVATE probeplace::io)

probeplace_test(test_scene scene test_scene.cpp)
target_link_libraries(test_scene PRIVATE probeplace::scene)
probeplace_test(test_bake bake test_bake.cpp)
target_link_libraries(test_bake PRIVATE probeplace::bake)
probeplace_test(test_gltf scene test_gltf.cpp)
target_link_libraries(test_gltf PRIVATE probeplace::scene PkgConfig::probeplace_stb)
foreach(_t test_scene test_bake test_gltf)
  target_compile_definitions(${_t} PRIVATE PROBEPLACE_SHARED_SCENES_DIR="${PROJECT_SOURCE_DIR}/../shared/scenes")
  probeplace_uses_openmesh(${_t})
endforeach()

probeplace_test(test_visibility bake test_visibility.cpp)
target_link_libraries(test_visibility PRIVATE probeplace::bake probeplace::knn)
probeplace_test(test_placement vdb test_placement.cpp)
target_link_libraries(test_placement PRIVATE probeplace_vdb_compiled probeplace::scene probeplace::bake)
probeplace_uses_openmesh(test_placement)

probeplace_test(test_vdb vdb test_vdb.cpp)
target_link_libraries(test_vdb PRIVATE probeplace_vdb_compiled probeplace::io)

if(CGAL_FOUND)
  probeplace_test(test_delaunay_cgal connectivity test_delaunay_cgal.cpp)
  target_link_libraries(test_delaunay_cgal PRIVATE probeplace::core CGAL::CGAL)
  # CGAL's headers are not ours to keep warning-free.
  target_compile_options(test_delaunay_cgal PRIVATE -Wno-pedantic)
else()
  message(STATUS "probeplace: CGAL not found, the CGAL oracle test is skipped")
endif()

# The core and runtime headers must compile with nothing but GLM and the standard library.
add_test(NAME core_headers_are_glm_only
  COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER} -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/core_only.cpp
          -DINCLUDE=${PROJECT_SOURCE_DIR}/include -P ${CMAKE_CURRENT_SOURCE_DIR}/check_core_only.cmake)
set_tests_properties(core_headers_are_glm_only PROPERTIES LABELS core)
# What runtime.hpp says an engine copies: it, core/geometry.hpp and core/visibility.hpp, with GLM.
add_test(NAME runtime_header_needs_geometry_only
  COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER} -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/runtime_only.cpp
          -DINCLUDE=${PROJECT_SOURCE_DIR}/include "-DPROBEPLACE_ALLOWED=runtime\\.hpp|core/geometry\\.hpp|core/visibility\\.hpp"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_core_only.cmake)
set_tests_properties(runtime_header_needs_geometry_only PROPERTIES LABELS core)

# A consumer project builds against the installed package.
add_test(NAME consumer_against_installed_package
  COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer
          -DGENERATOR=${CMAKE_GENERATOR} -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.cmake)
set_tests_properties(consumer_against_installed_package PROPERTIES LABELS core TIMEOUT 600)

if(TARGET probeplace_cli)
  probeplace_test(test_cli cli test_cli.cpp)
  target_link_libraries(test_cli PRIVATE probeplace::knn probeplace::refit probeplace::io probeplace_vdb_compiled)
  target_compile_definitions(test_cli PRIVATE PROBEPLACE_CLI="$<TARGET_FILE:probeplace_cli>")
  add_dependencies(test_cli probeplace_cli)
  probeplace_test(test_hostile cli test_hostile.cpp)
  target_link_libraries(test_hostile PRIVATE probeplace::io probeplace::scene probeplace_vdb_compiled)
  probeplace_uses_openmesh(test_hostile)
  probeplace_test(test_catalogue cli test_catalogue.cpp)
  target_link_libraries(test_catalogue PRIVATE probeplace::io probeplace::scene)
  target_compile_definitions(test_catalogue PRIVATE PROBEPLACE_CLI="$<TARGET_FILE:probeplace_cli>")
  add_dependencies(test_catalogue probeplace_cli)
  probeplace_uses_openmesh(test_catalogue)
  target_compile_definitions(test_hostile PRIVATE PROBEPLACE_CLI="$<TARGET_FILE:probeplace_cli>"
                                                 PROBEPLACE_FINDINGS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/fuzz/findings")
  add_dependencies(test_hostile probeplace_cli)

  find_package(PkgConfig REQUIRED)
  probeplace_test(test_run pipeline test_run.cpp)
  target_link_libraries(test_run PRIVATE probeplace::io probeplace::knn probeplace::refit probeplace_vdb_compiled PkgConfig::probeplace_stb)
  target_compile_definitions(test_run PRIVATE PROBEPLACE_CLI="$<TARGET_FILE:probeplace_cli>"
                                              PROBEPLACE_SHARED_SCENES_DIR="${PROJECT_SOURCE_DIR}/../shared/scenes"
                                              PROBEPLACE_ENGINE_RUNTIME="$<TARGET_FILE:engine_runtime>")
  add_dependencies(test_run probeplace_cli engine_runtime)

  probeplace_test(test_shards bake test_shards.cpp)
  target_link_libraries(test_shards PRIVATE probeplace::io probeplace_vdb_compiled)
  target_compile_definitions(test_shards PRIVATE PROBEPLACE_CLI="$<TARGET_FILE:probeplace_cli>"
                                                 PROBEPLACE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(test_shards probeplace_cli)

  probeplace_test(test_viewer viewer test_viewer.cpp)
  target_link_libraries(test_viewer PRIVATE probeplace::io probeplace::scene PkgConfig::probeplace_stb)
  target_compile_definitions(test_viewer PRIVATE PROBEPLACE_CLI="$<TARGET_FILE:probeplace_cli>")
  add_dependencies(test_viewer probeplace_cli)
  probeplace_uses_openmesh(test_viewer)

  probeplace_test(test_engines engines test_engines.cpp)
  target_link_libraries(test_engines PRIVATE probeplace::io probeplace::knn probeplace_vdb_compiled)
  target_compile_definitions(test_engines PRIVATE PROBEPLACE_CLI="$<TARGET_FILE:probeplace_cli>"
                                                  PROBEPLACE_SHARED_SCENES_DIR="${PROJECT_SOURCE_DIR}/../shared/scenes")
  add_dependencies(test_engines probeplace_cli)
endif()

# The Unity editor script parses and type-checks against the stub of the UnityEngine and
# UnityEditor types it uses (Unity itself is not available here; integrations/unity/README.md).
find_program(PROBEPLACE_MCS mcs)
if(PROBEPLACE_MCS)
  add_test(NAME unity_importer_compiles
    COMMAND ${PROBEPLACE_MCS} -target:library -warnaserror+ -out:${CMAKE_CURRENT_BINARY_DIR}/ProbeplaceImporter.dll
            ${PROJECT_SOURCE_DIR}/integrations/unity/Stub/UnityStub.cs
            ${PROJECT_SOURCE_DIR}/integrations/unity/Editor/ProbeplaceImporter.cs)
  set_tests_properties(unity_importer_compiles PROPERTIES LABELS engines TIMEOUT 120)
endif()

if(TARGET probeplace_benchmarks)
  add_test(NAME benchmarks_smoke
    COMMAND probeplace_benchmarks --benchmark_filter=smoke --benchmark_min_time=0.001)
  set_tests_properties(benchmarks_smoke PROPERTIES LABELS core TIMEOUT 300)
endif()
