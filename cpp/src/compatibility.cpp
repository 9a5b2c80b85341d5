// Copyright aerloc authors.
#include "aerloc/compatibility.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace aerloc {
namespace {

std::string joined(const std::vector<std::string>& names) {
  std::string text;
  for (const std::string& n : names) text += (text.empty() ? "" : ",") + n;
  return text;
}

}  // namespace

std::string grid_model_problem(const DescriptorGrid& grid, const std::string& grid_path, const EmbedderInfo& model,
                               const std::string& model_path) {
  const std::string g = "descriptor grid '" + grid_path + "'", m = "image model '" + model_path + "'";
  if (model.declares("aerloc.embedding_dim") && grid.dim() != model.embedding_dim)
    return g + " has " + std::to_string(grid.dim()) + "-D descriptors but " + m + " makes " +
           std::to_string(model.embedding_dim) + "-D ones";
  // The grid's input size is what the localiser feeds the model: another one is not what it was
  // trained on.
  if (model.declares("aerloc.input_px") && grid.input_px() > 0 && grid.input_px() != model.input_px)
    return g + " was made from " + std::to_string(grid.input_px()) + "-px crops but " + m + " takes " +
           std::to_string(model.input_px) + "-px ones: make the grid with this model";
  if (!model.map_model_sha256.empty() && !grid.model_sha256().empty() &&
      grid.model_sha256() != model.map_model_sha256)
    return g + " was made by another map model (sha256 " + grid.model_sha256() + ", " + m + " goes with " +
           model.map_model_sha256 + "): rerun python -m train.grid with this model's map.onnx";
  // Both are decimal metres written by the same export; allow for rounding in the text form.
  if (model.declares("aerloc.footprint_m") && grid.footprint_m() > 0 &&
      std::fabs(grid.footprint_m() - model.footprint_m) > 1e-6 * model.footprint_m) {
    std::ostringstream os;
    os << g << " describes " << grid.footprint_m() << " m crops but " << m << " was trained on "
       << model.footprint_m << " m ones: make the grid with this model's footprint";
    return os.str();
  }
  return {};
}

std::string terrain_map_grid_problem(const TerrainMap& map, const std::string& map_path, const DescriptorGrid& grid,
                                     const std::string& grid_path) {
  const std::string t = "terrain map '" + map_path + "'", g = "descriptor grid '" + grid_path + "'";
  if (!map.crs().empty() && map.crs() != grid.crs()) return t + " is in " + map.crs() + " but " + g + " in " + grid.crs();
  const Bounds a = map.bounds(), b = grid.bounds();
  if (a.max_x <= b.min_x || b.max_x <= a.min_x || a.max_y <= b.min_y || b.max_y <= a.min_y)
    return t + " does not overlap the area of " + g;
  return {};
}

std::string terrain_model_problem(bool object_detector, const DenseModelInfo& model, const std::string& model_path,
                                  const TerrainMap& map) {
  if (object_detector) {
    if (std::find(model.classes.begin(), model.classes.end(), map.object_class()) == model.classes.end())
      return "object detector '" + model_path + "' detects " + joined(model.classes) +
             " but the terrain map's objects are " + map.object_class();
  } else if (model.classes != map.class_names()) {
    return "terrain classifier '" + model_path + "' predicts " + joined(model.classes) + " but the terrain map has " +
           joined(map.class_names());
  }
  if (!model.decoding_sha256.empty() && !map.decoding_sha256().empty() &&
      model.decoding_sha256 != map.decoding_sha256())
    return "model '" + model_path + "' was trained on another map colour decoding than the terrain map's " +
           "(rerun python -m train.terrain_map)";
  return {};
}

}  // namespace aerloc
