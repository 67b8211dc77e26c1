/// @file
/// @brief Everything probeplace offers, in one include (core, runtime, k-nearest, file I/O).
#pragma once

#include "probeplace/core.hpp"
#include "probeplace/runtime.hpp"
#include "probeplace/knn.hpp"
#include "probeplace/io/probe_set.hpp"
#include "probeplace/vdb.hpp"
