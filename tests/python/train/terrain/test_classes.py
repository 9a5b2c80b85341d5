"""train.map_classes: colour decoding on synthetic maps with known colours, JPEG robustness,
text labels, building instances, the decoding hash, and real tiles (when the data is there)."""
import io

import numpy as np
import pytest
from PIL import Image

from train.embedding.data import decode_tile
from train.terrain import classes as mc
from train.terrain.classes import (BUILDING, CLASSES, OTHER, ROAD, UNKNOWN, VEGETATION, WATER,
                                   building_instances, decode_map, decoding_sha256, majority_vote,
                                   nearest_reference)

COLOUR = {OTHER: (232, 228, 220), BUILDING: (244, 241, 236), ROAD: (252, 252, 252),
          VEGETATION: (200, 220, 172), WATER: (176, 208, 252)}


def synthetic_map() -> tuple[np.ndarray, np.ndarray]:
    """A 120×120 map: background, a park, a lake, a street, an orange highway and three
    buildings; returns (RGB image, true classes)."""
    truth = np.full((120, 120), OTHER, np.uint8)
    truth[10:50, 10:50] = VEGETATION
    truth[70:110, 70:110] = WATER
    truth[:, 56:64] = ROAD
    truth[60:68, :] = ROAD
    truth[15:30, 75:95] = BUILDING
    truth[35:45, 75:85] = BUILDING
    truth[80:100, 10:40] = BUILDING
    image = np.zeros((120, 120, 3), np.uint8)
    for cls, colour in COLOUR.items():
        image[truth == cls] = colour
    image[60:68, :] = (250, 156, 36)   # the horizontal road is a highway
    truth[60:68, :] = ROAD
    return image, truth


def jpeg(image: np.ndarray, quality: int) -> np.ndarray:
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="JPEG", quality=quality)
    return np.asarray(Image.open(buffer).convert("RGB"))


def test_exact_colours_decode_to_their_classes():
    image, truth = synthetic_map()
    assert np.array_equal(nearest_reference(image), truth)
    # The 3×3 vote only rounds convex corners: a corner pixel has 4 of 9 votes.
    wrong = np.argwhere(decode_map(image) != truth)
    assert len(wrong) == 4 * 6   # the corners of the park, the lake and the three buildings
    assert {(int(r), int(c)) for r, c in wrong} >= {(10, 10), (10, 49), (49, 10), (49, 49)}
    for _, colour, cls in mc.REFERENCE_COLOURS:
        pixel = np.array(colour, np.uint8).reshape(1, 1, 3)
        assert nearest_reference(pixel)[0, 0] == cls


def test_text_labels_take_their_surroundings_class():
    image, truth = synthetic_map()
    image[20:26, 20:44] = (60, 60, 60)     # a dark label across the park
    assert (nearest_reference(image)[20:26, 20:44] == UNKNOWN).all()
    assert (decode_map(image)[20:26, 20:44] == VEGETATION).all()


def test_jpeg_artefacts_are_absorbed():
    image, truth = synthetic_map()
    decoded = decode_map(jpeg(image, 75))
    # Away from class boundaries (one pixel each side) the JPEG decodes as drawn.
    boundaries = np.zeros_like(truth, bool)
    boundaries[:-1] |= truth[:-1] != truth[1:]
    boundaries[1:] |= truth[:-1] != truth[1:]
    boundaries[:, :-1] |= truth[:, :-1] != truth[:, 1:]
    boundaries[:, 1:] |= truth[:, :-1] != truth[:, 1:]
    assert (decoded[~boundaries] == truth[~boundaries]).mean() > 0.995
    assert (decoded == truth).mean() > 0.97


def test_majority_vote_removes_specks_and_fills_large_unknown_regions():
    labels = np.full((9, 9), OTHER, np.uint8)
    labels[4, 4] = BUILDING               # a single stray pixel
    labels[:, 7:] = UNKNOWN               # a wide unknown strip next to water
    labels[:, 6] = WATER
    voted = majority_vote(labels)
    assert voted[4, 4] == OTHER
    assert (voted[:, 7:] == WATER).all()
    with pytest.raises(ValueError, match="no map pixel is near any reference colour"):
        majority_vote(np.full((4, 4), UNKNOWN, np.uint8))


def test_decode_rejects_a_non_rgb_array():
    with pytest.raises(ValueError, match="H×W×3 RGB"):
        decode_map(np.zeros((10, 10), np.uint8))


def test_building_instances_are_components_with_boxes_and_centroids():
    _, truth = synthetic_map()
    classes = truth.copy()
    classes[2:4, 2:4] = BUILDING           # 4 px: below the minimum area
    classes[100, 100] = BUILDING           # touches nothing 4-connected
    classes[101, 101] = BUILDING           # diagonal neighbour of the pixel above: separate
    instances = building_instances(classes, min_area_px=20)
    assert sorted(i.box for i in instances) == [(10, 80, 40, 100), (75, 15, 95, 30),
                                                (75, 35, 85, 45)]
    by_box = {i.box: i for i in instances}
    assert by_box[(75, 15, 95, 30)].area_px == 300
    assert by_box[(75, 15, 95, 30)].centroid == pytest.approx((85.0, 22.5))
    assert len(building_instances(classes, min_area_px=1)) == 6
    assert [i.box for i in building_instances(classes, 20, max_area_px=299)] == [(75, 35, 85, 45)]
    assert building_instances(np.zeros((5, 5), np.uint8)) == []


def test_decoding_hash_names_the_table(monkeypatch):
    digest = decoding_sha256()
    assert len(digest) == 64 and digest == decoding_sha256()
    monkeypatch.setattr(mc, "DISTANCE_CUT", mc.DISTANCE_CUT + 1)
    assert decoding_sha256() != digest
    assert len(CLASSES) == 5 and CLASSES[0] == "other"


def test_real_tile_decodes_to_plausible_classes(real_data_root):
    # train/295 is a park with a stream (docs/terrain_decoding.png); train/21 row houses.
    park = decode_map(decode_tile(real_data_root / "train" / "295.jpg", 1)[3:].transpose(1, 2, 0))
    assert mc.class_frequencies(park)[VEGETATION] > 0.8
    houses = decode_map(decode_tile(real_data_root / "train" / "21.jpg", 1)[3:].transpose(1, 2, 0))
    shares = mc.class_frequencies(houses)
    assert shares[BUILDING] > 0.1 and shares[ROAD] > 0.1 and shares[WATER] == 0
    assert len(building_instances(houses)) > 100
