// Copyright aerloc authors.
//
// Whether the map side and the camera side of a run were made for each other: a descriptor grid
// made for another image model gives meaningless likelihoods (or none), a terrain map of another
// area weighs every particle as off the map. Checked once at start-up, before the first frame.
// Every function returns the one-line problem naming both files, empty when there is none.
#pragma once

#include <string>

#include "aerloc/dense_model.hpp"
#include "aerloc/embedder.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/terrain_map.hpp"

namespace aerloc {

/// The grid against the image model's metadata (docs/model_format.md): descriptor dimension,
/// input size, the map model's sha256 and the footprint. Only what the model declares is
/// checked; a model without metadata is checked by the embedder's first forward pass (its
/// dimension).
std::string grid_model_problem(const DescriptorGrid& grid, const std::string& grid_path, const EmbedderInfo& model,
                               const std::string& model_path);

/// The terrain map against the grid: the particles live in the grid's bounds and frame, so the
/// map must be in the grid's CRS (when it declares one) and overlap its area.
std::string terrain_map_grid_problem(const TerrainMap& map, const std::string& map_path, const DescriptorGrid& grid,
                                     const std::string& grid_path);

/// The second paper's camera-side model against the terrain map: the measurement models compare
/// them class by class, so the terrain classifier's classes must be the map's, in the same order
/// (`object_detector` false), or the map's object class one of the detector's (true); and both
/// must come from the same map colour decoding (python -m train.terrain_map).
std::string terrain_model_problem(bool object_detector, const DenseModelInfo& model, const std::string& model_path,
                                  const TerrainMap& map);

}  // namespace aerloc
