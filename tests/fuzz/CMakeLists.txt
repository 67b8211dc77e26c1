# libFuzzer harnesses, one per reader (scripts/fuzz builds and runs them). Clang only: libFuzzer
# is Clang's. Each is built with AddressSanitizer and UndefinedBehaviorSanitizer, so that a
# memory error or undefined behaviour is a crash the fuzzer reports.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "PROBEPLACE_BUILD_FUZZERS needs Clang (CXX=clang++): libFuzzer is part of it")
endif()
set(PROBEPLACE_FUZZERS probes points positions scene mtl mesh vdb)
# The .vdb harness is built without ASan: OpenVDB (not instrumented) allocates whatever sizes a
# damaged file states, which ASan's allocator aborts on where a release build gets bad_alloc,
# which the reader turns into a refusal. Its memory stays bounded by -rss_limit_mb.
foreach(name IN LISTS PROBEPLACE_FUZZERS)
  set(sanitizers fuzzer,address,undefined)
  if(name STREQUAL "vdb")
    set(sanitizers fuzzer,undefined)
  endif()
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=${sanitizers} -fno-sanitize-recover=undefined
                                              -fno-omit-frame-pointer -g -Wall -Wextra)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=${sanitizers})
endforeach()
target_link_libraries(fuzz_probes PRIVATE probeplace::io)
target_link_libraries(fuzz_points PRIVATE probeplace::io)
target_link_libraries(fuzz_positions PRIVATE probeplace::io)
target_link_libraries(fuzz_scene PRIVATE probeplace::scene)
target_link_libraries(fuzz_mtl PRIVATE probeplace::scene)
target_link_libraries(fuzz_mesh PRIVATE probeplace::scene)
target_link_libraries(fuzz_vdb PRIVATE probeplace::vdb probeplace::io)
