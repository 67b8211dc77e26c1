/// @file
/// @brief The core layer in one include: encodings, error metric, Delaunay connectivity and the
/// simplifier. Depends on GLM and the standard library only.
#pragma once

#include "probeplace/core/error.hpp"
#include "probeplace/core/budget.hpp"
#include "probeplace/core/directions.hpp"
#include "probeplace/core/encodings.hpp"
#include "probeplace/core/metric.hpp"
#include "probeplace/core/predicates.hpp"
#include "probeplace/core/delaunay.hpp"
#include "probeplace/core/delaunay_connectivity.hpp"
#include "probeplace/core/visibility.hpp"
#include "probeplace/core/visible_delaunay.hpp"
#include "probeplace/core/parallel.hpp"
#include "probeplace/core/simplifier.hpp"
#include "probeplace/core/synthetic.hpp"
#include "probeplace/core/probe_set.hpp"
#include "probeplace/core/bake_shards.hpp"
