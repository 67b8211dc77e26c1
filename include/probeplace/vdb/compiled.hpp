/// @file
/// @brief How the OpenVDB layer is compiled: header-only (the default) or once, in one
/// translation unit of the user's choice.
///
/// OpenVDB's point and mesh tools take tens of seconds to compile in every translation unit
/// that instantiates them. A project that includes the layer in many of them can compile it
/// once instead, the way single-file libraries such as stb do:
/// - define PROBEPLACE_VDB_COMPILED in every translation unit (e.g. as a compile definition of
///   the target): the layer's headers then declare its functions and include only
///   <openvdb/openvdb.h>;
/// - in exactly one .cpp, also define PROBEPLACE_VDB_IMPLEMENTATION before including
///   probeplace/vdb.hpp and probeplace/vdb/placement.hpp: that file holds the definitions.
/// Both modes compile the same code; probeplace's own tools and tests use the compiled one
/// (examples/vdb_layer.cpp).
#pragma once

#if defined(PROBEPLACE_VDB_COMPILED)
#define PROBEPLACE_VDB_INLINE
#if defined(PROBEPLACE_VDB_IMPLEMENTATION)
#define PROBEPLACE_VDB_DEFINITIONS 1
#else
#define PROBEPLACE_VDB_DEFINITIONS 0
#endif
#else
#define PROBEPLACE_VDB_INLINE inline
#define PROBEPLACE_VDB_DEFINITIONS 1
#endif
