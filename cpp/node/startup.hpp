// Copyright aerloc authors.
//
// Everything aerloc_node loads before its first frame, in the order that makes a bad file a
// one-line error before any slow work: the calibrated likelihood table, offline mode's files
// (an output log that would destroy something, then every event header of the input log), the
// camera calibration, the grid (its CRS must be metric and describe its coordinates), the models
// and terrain map (checked against the grid: compatibility.hpp), --prior's initialisation, the
// rectifier.
#pragma once

#include <memory>
#include <string>

#include "aerloc/georeference.hpp"
#include "aerloc/grid.hpp"
#include "aerloc/localiser.hpp"
#include "aerloc/nadir_rectifier.hpp"
#include "aerloc/visual_attitude.hpp"
#include "options.hpp"

namespace aerloc_node {

struct LoadedNode {
  std::shared_ptr<const aerloc::DescriptorGrid> grid;
  std::unique_ptr<aerloc::Georeference> geo;  ///< of the grid's CRS
  std::unique_ptr<aerloc::Localiser> localiser;
  std::unique_ptr<aerloc::NadirRectifier> rectifier;  ///< --camera only
  std::unique_ptr<aerloc::VisualAttitude> visual_attitude;  ///< --camera with --visual-attitude on
  /// "aerloc_node: ready: grid ..." without the inputs: what was loaded, for the ready line.
  std::string ready;
};

/// models/NAME beside the executable's directory (an installed or built tree) when it exists,
/// else ./models/NAME: where --model, --terrain-model and --detector-model are looked for.
std::string default_model_path(const std::string& name);

/// Loads and checks everything `o` names into `out`; returns the first problem, one line
/// naming the file (empty: loaded).
std::string load_node(const NodeOptions& o, LoadedNode* out);

}  // namespace aerloc_node
