"""train.detection.export: train → export → evaluate, and one-line errors on bad input."""
import json

import numpy as np
import onnx
import pytest

from train.core.config import CONFIG_NAME
from train.detection.data import BuildingStore, DetectionBatchSampler
from train.detection.export import ONNX_NAME, onnx_predict
from train.embedding.export import main as export_main
from train.evaluation.evaluate import main as evaluate_main
from train.terrain import classes as map_classes
from train.training.onnx_io import read_metadata
from train.training.trainer import train



def test_train_export_evaluate(skeleton_config, tmp_path, capsys):
    run = tmp_path / "run"
    last = train(skeleton_config, run, until_step=2)
    assert last["step"] == 2
    last = train(skeleton_config, run)  # resumes
    assert last["step"] == 4 and last["tune_f1"] != ""
    models = tmp_path / "models"
    export_main(["--run", str(run), "--out", str(models), "--parity-crops", "4"])
    path = models / ONNX_NAME
    graph = onnx.load(str(path)).graph
    assert [o.name for o in graph.output] == ["heatmap", "box"]
    assert "Identity" not in {node.op_type for node in graph.node}
    meta = read_metadata(path)
    assert meta["aerloc.kind"] == "detector" and meta["aerloc.object_classes"] == "building"
    assert (meta["aerloc.input_px"], meta["aerloc.output_stride_px"]) == ("32", "4")
    assert float(meta["aerloc.metres_per_pixel"]) == pytest.approx(1.0)
    assert meta["aerloc.decoding_sha256"] == map_classes.decoding_sha256()
    heatmap, box = onnx_predict(path)(np.full((3, 3, 32, 32), 128, np.float32))
    assert heatmap.shape == (3, 1, 8, 8) and box.shape == (3, 4, 8, 8)
    assert ((heatmap >= 0) & (heatmap <= 1)).all()
    evaluate_main(["detector", "--models", str(models), "--crops", "10"])
    result = json.loads((models / "detector_val.json").read_text())
    assert result["summary"]["threshold"] == float(meta["aerloc.detection_threshold"])
    assert result["crops"] == 10 and 0 <= result["summary"]["recall"] <= 1
    assert "precision" in capsys.readouterr().out


def test_bad_inputs_fail_with_one_line_errors(tmp_path, skeleton_config):
    with pytest.raises(SystemExit, match="detector.yaml is missing"):
        evaluate_main(["detector", "--models", str(tmp_path)])
    with pytest.raises(SystemExit, match="--crops must be"):
        evaluate_main(["detector", "--models", str(tmp_path), "--crops", "0"])
    run = tmp_path / "run"
    run.mkdir()
    (run / CONFIG_NAME).write_text("task: detector\n")
    with pytest.raises(SystemExit, match="checkpoint.pt is missing"):
        export_main(["--run", str(run), "--out", str(tmp_path / "models")])
    with pytest.raises(ValueError, match="leaves no training tile"):
        DetectionBatchSampler(BuildingStore(skeleton_config, "val"),
                                       {**skeleton_config, "detector": {
                                           **skeleton_config["detector"], "tune_tiles": 2}}, 0)
