// Deterministic procedural scenes. Each is a SlabSource computed slice by
// slice, so even the largest converts out-of-core. The built-in default scene
// is "phantom".
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "sparse/slab_source.h"

namespace svi::sparse {

struct SceneDescription {
    std::string name;
    std::string summary;
    uint64_t defaultSize;
};

/// phantom, cloud, marschner-lobb, thin, sparse.
const std::vector<SceneDescription>& scenes();

/// A scene of size^3 voxels (the sparse scene may be any size). Throws
/// InputError for an unknown name, listing the known ones.
std::unique_ptr<SlabSource> makeScene(const std::string& name, uint64_t size);

inline const char* const kDefaultScene = "phantom";

}  // namespace svi::sparse
