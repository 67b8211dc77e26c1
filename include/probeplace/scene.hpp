/// @file
/// @brief The scene layer: Scene, mesh loading through OpenMesh, MTL materials, the scene
/// description file and the built-in scenes. Needs OpenMesh and nlohmann-json.
#pragma once

#include "probeplace/scene/builtin.hpp"
#include "probeplace/scene/mesh_loader.hpp"
#include "probeplace/scene/obj_materials.hpp"
#include "probeplace/scene/scene.hpp"
#include "probeplace/scene/scene_file.hpp"
