"""train.detection.statistics: where the detector's peaks fall on the map."""
import numpy as np
import pytest

from train.detection.data import BuildingStore
from train.detection.network import STRIDE
from train.detection.statistics import peaks_on_components



def test_peaks_on_components_attributes_each_peak_to_the_ground_under_it(skeleton_config):
    store = BuildingStore(skeleton_config, "val")
    cells = skeleton_config["data"]["input_px"] // STRIDE

    def one_peak_at_the_centre(images):
        heatmap = np.zeros((len(images), 1, cells, cells), np.float32)
        heatmap[:, 0, cells // 2, cells // 2] = 1.0
        box = np.zeros((len(images), 4, cells, cells), np.float32)
        box[:, 2:] = 2.0
        return heatmap, box

    result = peaks_on_components(one_peak_at_the_centre, store, skeleton_config, 30, 0, 0.5)
    assert sum(result["peaks"].values()) == 30
    footprint = skeleton_config["data"]["footprint_m"]
    assert sum(result["area_m2"].values()) == pytest.approx(30 * footprint ** 2)
    # The synthetic tiles have no component above 2000 m², but buildings and open ground.
    assert result["peaks"]["merged"] == 0 and result["area_m2"]["merged"] == 0
    assert result["peaks"]["object"] > 0 and result["peaks"]["other"] > 0
