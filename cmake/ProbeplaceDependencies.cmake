# Finds probeplace's dependencies as Debian 12 ships them. Shared by the build and by the
# installed probeplaceConfig.cmake, so that a consumer resolves the same imported targets.
find_package(glm CONFIG REQUIRED)            # glm::glm
find_package(nanoflann CONFIG REQUIRED)      # nanoflann::nanoflann
find_package(nlohmann_json CONFIG REQUIRED)  # nlohmann_json::nlohmann_json
find_package(Eigen3 3.3 CONFIG REQUIRED)     # Eigen3::Eigen (the refit layer)
find_package(OpenMesh CONFIG REQUIRED)       # OpenMeshCore, OpenMeshTools (no version file)
find_package(TinyGLTF CONFIG REQUIRED)       # TinyGLTF::TinyGLTF (glTF 2.0 scenes)
find_package(meshoptimizer CONFIG REQUIRED)  # meshoptimizer::meshoptimizer (display meshes for the viewer)
find_package(PkgConfig REQUIRED)
if(NOT TARGET PkgConfig::probeplace_stb)     # Debian's libstb: stb_image_write (the pictures layer)
  pkg_check_modules(probeplace_stb REQUIRED IMPORTED_TARGET GLOBAL stb)
endif()
find_package(embree 3.13 CONFIG REQUIRED)    # embree
# TBB must be found before OpenVDB's module folder is added: that folder ships an older FindTBB.
find_package(TBB CONFIG REQUIRED)            # TBB::tbb
if(NOT TARGET OpenVDB::openvdb)
  foreach(_pp_dir ${CMAKE_LIBRARY_ARCHITECTURE} x86_64-linux-gnu aarch64-linux-gnu)
    if(EXISTS /usr/lib/${_pp_dir}/cmake/OpenVDB/FindOpenVDB.cmake)
      list(APPEND CMAKE_MODULE_PATH /usr/lib/${_pp_dir}/cmake/OpenVDB)
      break()
    endif()
  endforeach()
  find_package(OpenVDB REQUIRED)             # OpenVDB::openvdb, needs libboost-iostreams-dev
endif()
