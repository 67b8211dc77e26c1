/// @file
/// @brief The scene layer: Scene, mesh loading through OpenMesh, MTL materials, the scene
/// description file, glTF 2.0 (tinygltf) and the built-in scenes. Needs OpenMesh, tinygltf and
/// nlohmann-json.
#pragma once

#include "probeplace/scene/builtin.hpp"
#include "probeplace/scene/gltf_loader.hpp"
#include "probeplace/scene/mesh_loader.hpp"
#include "probeplace/scene/obj_materials.hpp"
#include "probeplace/scene/scene.hpp"
#include "probeplace/scene/scene_file.hpp"
