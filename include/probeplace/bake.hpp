/// @file
/// @brief The bake layer: Embree scene wrappers, the path tracer and the TBB probe baker.
/// Needs Embree 3 and TBB.
#pragma once

#include "probeplace/bake/baker.hpp"
#include "probeplace/bake/embree_scene.hpp"
#include "probeplace/bake/path_tracer.hpp"
#include "probeplace/bake/sampling.hpp"
