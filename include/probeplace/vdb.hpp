/// @file
/// @brief The OpenVDB layer (core + OpenVDB): the probe field as `.vdb`.
#pragma once

#include "probeplace/core.hpp"
#include "probeplace/vdb/probe_field.hpp"
#include "probeplace/vdb/bake_files.hpp"
