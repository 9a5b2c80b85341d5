from tests.python.train.evaluation.test_evaluate import oracle
from train.evaluation.position import evaluate_position


def test_position_oracle_finds_no_moved_map_nearer_than_the_true_one(tiny_config):
    """The pixel oracle: the map at the image's own pose matches, the same yaw moved by a few
    metres on the synthetic 8 m blocks does not (offsets within the 120 m tiles' middle)."""
    result = evaluate_position(oracle, tiny_config, places=50, split="val", seed=0,
                                        offsets_m=(4.0, 8.0, 16.0, 32.0))
    distances = result["mean_distance_by_offset_m"]
    assert list(distances) == [0.0, 4.0, 8.0, 16.0, 32.0]
    assert distances[0.0] < 0.2 * min(list(distances.values())[1:])
    assert result["moved_map_nearer_by_offset_m"] == {4.0: 0.0, 8.0: 0.0, 16.0: 0.0, 32.0: 0.0}
