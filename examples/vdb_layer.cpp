// The OpenVDB layer compiled once, for probeplace's own tool, tests and benchmarks: the targets
// that link probeplace_vdb_compiled get PROBEPLACE_VDB_COMPILED and see declarations only (see
// probeplace/vdb/compiled.hpp). Each of them spent 40-120 s compiling OpenVDB's point and mesh
// tools before.
#define PROBEPLACE_VDB_IMPLEMENTATION
#include "probeplace/vdb.hpp"
#include "probeplace/vdb/placement.hpp"
