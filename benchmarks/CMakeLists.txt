find_package(benchmark CONFIG REQUIRED)
find_package(CGAL CONFIG QUIET)

# -O3 here (the build type's level elsewhere); -march=native comes with PROBEPLACE_NATIVE, as
# for every own target: the library itself never requires it.
add_executable(probeplace_benchmarks bench_main.cpp bench_encodings.cpp bench_delaunay.cpp bench_simplifier.cpp
               bench_bake.cpp bench_placement.cpp bench_evaluation.cpp bench_refit.cpp)
target_link_libraries(probeplace_benchmarks PRIVATE probeplace::knn probeplace::refit probeplace::io probeplace::bake probeplace_vdb_compiled
                      benchmark::benchmark)
target_compile_definitions(probeplace_benchmarks PRIVATE
  PROBEPLACE_SHARED_SCENES_DIR="${PROJECT_SOURCE_DIR}/../shared/scenes")
probeplace_uses_openmesh(probeplace_benchmarks)
target_compile_options(probeplace_benchmarks PRIVATE -O3)
probeplace_own_target(probeplace_benchmarks)
if(CGAL_FOUND)
  target_link_libraries(probeplace_benchmarks PRIVATE CGAL::CGAL)
  target_compile_definitions(probeplace_benchmarks PRIVATE PROBEPLACE_BENCH_CGAL=1)
  target_compile_options(probeplace_benchmarks PRIVATE -Wno-pedantic)
endif()

# Quality figures of the whole pipeline (not timings): see the file comment.
add_executable(probeplace_quality quality.cpp)
target_link_libraries(probeplace_quality PRIVATE probeplace::knn probeplace::refit probeplace::io probeplace_vdb_compiled probeplace::bake)
target_compile_definitions(probeplace_quality PRIVATE
  PROBEPLACE_SHARED_SCENES_DIR="${PROJECT_SOURCE_DIR}/../shared/scenes")
probeplace_own_target(probeplace_quality)
probeplace_uses_openmesh(probeplace_quality)
