cmake_minimum_required(VERSION 3.16)
project(probeplace VERSION 0.1.0 LANGUAGES CXX)

# Tests, examples and benchmarks default to ON only when probeplace is the top-level project,
# so that add_subdirectory(probeplace) in an engine builds nothing but the INTERFACE targets.
set(PROBEPLACE_IS_TOP OFF)
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(PROBEPLACE_IS_TOP ON)
endif()
option(PROBEPLACE_BUILD_TESTS "Build the probeplace test suite" ${PROBEPLACE_IS_TOP})
option(PROBEPLACE_BUILD_EXAMPLES "Build the probeplace tool and examples" ${PROBEPLACE_IS_TOP})
option(PROBEPLACE_BUILD_BENCHMARKS "Build the probeplace benchmarks" ${PROBEPLACE_IS_TOP})
option(PROBEPLACE_WERROR "Treat warnings as errors in probeplace's own targets" OFF)
option(PROBEPLACE_SANITIZE "Build probeplace's own targets with ASan and UBSan" OFF)
option(PROBEPLACE_BUILD_FUZZERS "Build the libFuzzer harnesses of every reader (Clang only; scripts/fuzz)" OFF)
# The tool, tests and benchmarks are compiled for the building machine's CPU (AVX2 and FMA where
# it has them). OFF for binaries that must run on other x86-64 machines. Either way every own
# target is compiled with -ffp-contract=off: no multiply and add is fused into one rounding, so
# a native build gives the same bits as a portable one, and two instantiations of the same
# arithmetic (KNearestConnectivity<8> at k = 4 and KNearestConnectivity<4>) the same bits as
# each other. docs/building.md gives the reasoning.
option(PROBEPLACE_NATIVE "Compile probeplace's own targets with -march=native" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-ffp-contract=off PROBEPLACE_HAS_FP_CONTRACT_OFF)
set(PROBEPLACE_USE_NATIVE OFF)
if(PROBEPLACE_NATIVE AND NOT CMAKE_CROSSCOMPILING)
  check_cxx_compiler_flag(-march=native PROBEPLACE_HAS_MARCH_NATIVE)
  set(PROBEPLACE_USE_NATIVE ${PROBEPLACE_HAS_MARCH_NATIVE})
endif()
include(CMakePackageConfigHelpers)
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(ProbeplaceDependencies)

# ---------------------------------------------------------------- library targets
set(_pp_include "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")

add_library(probeplace_core INTERFACE)
add_library(probeplace::core ALIAS probeplace_core)
set_target_properties(probeplace_core PROPERTIES EXPORT_NAME core)
target_include_directories(probeplace_core INTERFACE ${_pp_include})
target_compile_features(probeplace_core INTERFACE cxx_std_17)
target_link_libraries(probeplace_core INTERFACE glm::glm)

# k-nearest connectivity (nanoflann) and the JSON formats (nlohmann-json) are light, but they are
# still not GLM, so they live outside core.hpp in targets of their own.
add_library(probeplace_knn INTERFACE)
add_library(probeplace::knn ALIAS probeplace_knn)
set_target_properties(probeplace_knn PROPERTIES EXPORT_NAME knn)
target_link_libraries(probeplace_knn INTERFACE probeplace_core nanoflann::nanoflann)

# The least-squares refit (refit.hpp) needs Eigen: a layer of its own, so that core stays GLM-only.
add_library(probeplace_refit INTERFACE)
add_library(probeplace::refit ALIAS probeplace_refit)
set_target_properties(probeplace_refit PROPERTIES EXPORT_NAME refit)
target_link_libraries(probeplace_refit INTERFACE probeplace_knn Eigen3::Eigen)

add_library(probeplace_io INTERFACE)
add_library(probeplace::io ALIAS probeplace_io)
set_target_properties(probeplace_io PROPERTIES EXPORT_NAME io)
target_link_libraries(probeplace_io INTERFACE probeplace_core nlohmann_json::nlohmann_json)

add_library(probeplace_scene INTERFACE)
add_library(probeplace::scene ALIAS probeplace_scene)
set_target_properties(probeplace_scene PROPERTIES EXPORT_NAME scene)
target_link_libraries(probeplace_scene INTERFACE probeplace_core probeplace_io OpenMeshCore OpenMeshTools TinyGLTF::TinyGLTF
                                                 meshoptimizer::meshoptimizer)

add_library(probeplace_bake INTERFACE)
add_library(probeplace::bake ALIAS probeplace_bake)
set_target_properties(probeplace_bake PROPERTIES EXPORT_NAME bake)
target_link_libraries(probeplace_bake INTERFACE probeplace_scene embree TBB::tbb)

add_library(probeplace_vdb INTERFACE)
add_library(probeplace::vdb ALIAS probeplace_vdb)
set_target_properties(probeplace_vdb PROPERTIES EXPORT_NAME vdb)
target_link_libraries(probeplace_vdb INTERFACE probeplace_core OpenVDB::openvdb)
# OpenVDB's headers are not ours to keep -Wpedantic clean; consumers see them as system headers.

# Report pictures (error curve, layer views, slices) as PNG: stb's easy_font and image_write.
add_library(probeplace_pictures INTERFACE)
add_library(probeplace::pictures ALIAS probeplace_pictures)
set_target_properties(probeplace_pictures PROPERTIES EXPORT_NAME pictures)
target_link_libraries(probeplace_pictures INTERFACE probeplace_knn PkgConfig::probeplace_stb)

add_library(probeplace_all INTERFACE)
add_library(probeplace::probeplace ALIAS probeplace_all)
set_target_properties(probeplace_all PROPERTIES EXPORT_NAME probeplace)
target_link_libraries(probeplace_all INTERFACE
  probeplace_core probeplace_knn probeplace_refit probeplace_io probeplace_scene probeplace_bake probeplace_vdb
  probeplace_pictures)

# ---------------------------------------------------------------- install and package
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS probeplace_core probeplace_knn probeplace_refit probeplace_io probeplace_scene probeplace_bake
                probeplace_vdb probeplace_pictures probeplace_all
        EXPORT probeplaceTargets)
set(PROBEPLACE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/probeplace)
install(EXPORT probeplaceTargets NAMESPACE probeplace:: DESTINATION ${PROBEPLACE_CMAKE_DIR})
configure_package_config_file(cmake/probeplaceConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/probeplaceConfig.cmake INSTALL_DESTINATION ${PROBEPLACE_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/probeplaceConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/probeplaceConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/probeplaceConfigVersion.cmake
              cmake/ProbeplaceDependencies.cmake
        DESTINATION ${PROBEPLACE_CMAKE_DIR})

# ---------------------------------------------------------------- our own targets
function(probeplace_own_target target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(PROBEPLACE_HAS_FP_CONTRACT_OFF)
    target_compile_options(${target} PRIVATE -ffp-contract=off)
  endif()
  if(PROBEPLACE_USE_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
  endif()
  if(PROBEPLACE_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(PROBEPLACE_SANITIZE)
    # UBSan's null, alignment and pointer-overflow checks instrument every memory access and
    # pointer step; they made the sanitized build 35% slower to compile (its CI share went past
    # 30 minutes on a 2 GHz 2-core VM). ASan reports the null dereferences and the out-of-bounds
    # accesses those lead to, and x86 tolerates misalignment (our type punning is memcpy); every
    # other UBSan check stays on.
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined
                                             -fno-sanitize=null,alignment,pointer-overflow
                                             -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()

# OpenMesh's VectorT leaves its members uninitialised by design, and GCC 12 reports that as
# -Wmaybe-uninitialized inside OpenMesh's own property code once it is inlined into a target.
# Targets that include the scene layer silence that one warning; everything else stays on.
function(probeplace_uses_openmesh target)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
  endif()
endfunction()

# The OpenVDB layer compiled once for our own targets (probeplace/vdb/compiled.hpp): eight of
# them use it, and its header-only definitions cost each of them 40-120 s of compile time.
if(PROBEPLACE_BUILD_EXAMPLES OR PROBEPLACE_BUILD_TESTS OR PROBEPLACE_BUILD_BENCHMARKS)
  add_library(probeplace_vdb_compiled STATIC examples/vdb_layer.cpp)
  target_link_libraries(probeplace_vdb_compiled PUBLIC probeplace_vdb)
  target_compile_definitions(probeplace_vdb_compiled PUBLIC PROBEPLACE_VDB_COMPILED)
  probeplace_own_target(probeplace_vdb_compiled)
endif()

if(PROBEPLACE_BUILD_EXAMPLES OR PROBEPLACE_BUILD_TESTS)
  add_subdirectory(examples)
endif()
if(PROBEPLACE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PROBEPLACE_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(PROBEPLACE_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
