/// @file
/// @brief The k-nearest connectivity policy (core + nanoflann).
#pragma once

#include "probeplace/core.hpp"
#include "probeplace/knn/knearest_connectivity.hpp"
