"""The node's image branch (OpenCV DNN in C++) computes the same descriptors as onnxruntime, on
real aerial crops: channel order, normalisation and the network itself agree across languages."""
import subprocess
from pathlib import Path

import numpy as np
import onnxruntime
import yaml
from PIL import Image

from train.core.geometry import render_views
from train.sim.area import load_area

REPO_ROOT = Path(__file__).resolve().parents[2]
MODELS = REPO_ROOT / "models"


def test_opencv_dnn_matches_onnxruntime_on_real_crops(executable, tmp_path):
    description = yaml.safe_load((MODELS / "model.yaml").read_text())
    size, footprint = description["input_px"], description["footprint_m"]
    area = load_area(REPO_ROOT / "demo")
    raster, transform = area.raster("aerial", factor=2)
    rng = np.random.default_rng(0)
    width_m, height_m = area.size_m
    x = transform.x0 + rng.uniform(150, width_m - 150, 6)
    y = transform.y0 - rng.uniform(150, height_m - 150, 6)
    crops = render_views(raster, transform, x, y, rng.uniform(-np.pi, np.pi, 6), footprint, size)
    crops = crops.round().clamp(0, 255).numpy().astype(np.uint8)  # what a camera would deliver
    paths = []
    for n, crop in enumerate(crops):
        paths.append(tmp_path / f"crop{n}.png")  # lossless, so both sides see the same pixels
        Image.fromarray(crop.transpose(1, 2, 0)).save(paths[-1])
    out = subprocess.run([str(executable("aerloc_embed")), str(MODELS / "image.onnx"), str(size), *map(str, paths)],
                         capture_output=True, text=True, check=True).stdout.splitlines()
    opencv = np.array([[float(v) for v in line.split()] for line in out])
    session = onnxruntime.InferenceSession(str(MODELS / "image.onnx"), providers=["CPUExecutionProvider"])
    (reference,) = session.run(None, {"image": crops.astype(np.float32)})
    assert opencv.shape == reference.shape == (6, description["embedding_dim"])
    np.testing.assert_allclose(opencv, reference, atol=1e-4)
    # Not a degenerate network: the crops are told apart.
    assert np.linalg.norm(reference[0] - reference[1]) > 1.0


def test_unreadable_image_is_a_one_line_error(executable, tmp_path):
    (tmp_path / "not-an-image.png").write_text("hello")
    result = subprocess.run([str(executable("aerloc_embed")), str(MODELS / "image.onnx"), "64",
                             str(tmp_path / "not-an-image.png")], capture_output=True, text=True)
    assert result.returncode == 1 and "not-an-image.png" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
