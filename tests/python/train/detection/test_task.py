"""train.detection.task: the detector trains under the shared loop."""
from tests.python.train.detection.conftest import SKELETON
from train.training.task import load_task_config
from train.training.trainer import train


def test_detector_learns_bright_roofs(skeleton_config, tmp_path):
    """A short run on the synthetic tiles finds most roofs: the loss, targets and decoding fit
    together (an untrained detector finds none)."""
    config = load_task_config(SKELETON, [f"data.root={skeleton_config['data']['root']}",
                                         f"data.cache_dir={skeleton_config['data']['cache_dir']}",
                                         "data.tile_gsd_m=1.0", "data.batch=8", "train.steps=150",
                                         "train.lr=0.01", "train.val_every=150",
                                         "train.checkpoint_every=150", "train.log_every=50",
                                         "train.val_crops=40"])
    last = train(config, tmp_path / "run")
    assert float(last["tune_recall"]) > 0.5 and float(last["tune_precision"]) > 0.5
