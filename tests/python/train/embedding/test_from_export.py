import numpy as np
import onnxruntime
import pytest
import torch

from train.embedding import export
from train.embedding.from_export import load_export
from train.embedding.model import EmbeddingModel
from train.training.task import task_of
from train.training.trainer import Trainer, initialise_from, train


@pytest.fixture
def exported(tiny_config, tmp_path):
    """A tiny run trained a few steps (BatchNorm statistics away from their initial values),
    exported as the shipped models are."""
    run, out = tmp_path / "run", tmp_path / "models"
    train(tiny_config, run)
    export.main(["--run", str(run), "--out", str(out)])
    return tiny_config, out


def onnx_descriptors(directory, name, views):
    """The exported float branch (map.onnx is its int8 copy)."""
    filename = export.MAP_FP32 if name == "map" else export.BRANCHES[name]
    session = onnxruntime.InferenceSession(str(directory / filename), providers=["CPUExecutionProvider"])
    return session.run(None, {name: views.numpy()})[0]


def training_batch(config, seed):
    task = task_of(config)
    return task.sampler(task.train_data(config), config, seed).sample()


def test_a_model_loaded_from_the_export_is_the_export_in_eval_and_in_training(exported):
    config, directory = exported
    batch = training_batch(config, seed=3)
    torch.manual_seed(1)
    model = EmbeddingModel.build(config)
    load_export(model, directory, batch["images"], batch["maps"])
    model.eval()
    with torch.no_grad():
        for name, views in (("image", batch["images"]), ("map", batch["maps"])):
            in_eval = getattr(model, name)(views)
            np.testing.assert_allclose(in_eval.numpy(), onnx_descriptors(directory, name, views),
                                       atol=1e-4)
            # The BatchNorm statistics were measured on this batch: training mode's batch
            # statistics are the same, so the branch trains on from the export's output.
            getattr(model, name).train()
            torch.testing.assert_close(getattr(model, name)(views), in_eval, atol=1e-3, rtol=0)


def test_initialise_from_an_export_leaves_the_sampling_stream_as_it_was(exported):
    config, directory = exported
    task = task_of(config)
    data = task.train_data(config)
    torch.manual_seed(0)
    trainer = Trainer(config, data)
    initialise_from(trainer, config, directory, quiet=True)
    fresh = Trainer(config, data)
    torch.testing.assert_close(trainer.sampler.sample()["images"], fresh.sampler.sample()["images"])
    views = training_batch(config, seed=4)["maps"]
    trainer.model.eval()
    with torch.no_grad():
        np.testing.assert_allclose(trainer.model.map(views).numpy(),
                                   onnx_descriptors(directory, "map", views), atol=1e-4)


def test_an_export_of_another_architecture_is_refused_with_its_file_named(exported):
    config, directory = exported
    config["model"]["map"]["widths"] = [8, 32]
    batch = training_batch(config, seed=0)
    with pytest.raises(ValueError, match="map_fp32.onnx: a convolution of shape"):
        load_export(EmbeddingModel.build(config), directory, batch["images"], batch["maps"])
    trainer = Trainer(config, task_of(config).train_data(config))
    with pytest.raises(SystemExit, match="train.init_from: .*map_fp32.onnx"):
        initialise_from(trainer, config, directory, quiet=True)


def test_an_export_at_another_input_size_gives_its_convolutions_and_a_fresh_projection(
        tiny_config, tmp_path):
    # Flattened feature maps grow with the input: a 24-px branch's projection cannot take the
    # 16-px export's, while every convolution can.
    for branch in ("image", "map"):
        tiny_config["model"][branch]["pooling"] = "flatten"
    run, directory = tmp_path / "run", tmp_path / "models"
    train(tiny_config, run)
    export.main(["--run", str(run), "--out", str(directory)])
    batch = training_batch(tiny_config, seed=3)
    same_size = EmbeddingModel.build(tiny_config)
    assert load_export(same_size, directory, batch["images"], batch["maps"]) == []
    larger = {**tiny_config, "data": {**tiny_config["data"], "input_px": 24}}
    torch.manual_seed(5)
    model = EmbeddingModel.build(larger)
    initial = model.image.projection.weight.detach().clone()
    larger_batch = training_batch(larger, seed=3)
    fresh = load_export(model, directory, larger_batch["images"], larger_batch["maps"])
    assert fresh == ["image.projection.weight", "map.projection.weight"]
    torch.testing.assert_close(model.image.projection.weight, initial)
    torch.testing.assert_close(model.image.projection.bias, same_size.image.projection.bias)
    # In eval mode each loaded convolution is the export's, whatever batch set its statistics.
    model.eval(), same_size.eval()
    with torch.no_grad():
        for name in ("image", "map"):
            views = larger_batch[f"{name}s"]
            torch.testing.assert_close(getattr(model, name).features(views),
                                       getattr(same_size, name).features(views),
                                       atol=1e-4, rtol=1e-4)


def test_an_export_with_a_float_map_onnx_and_no_fp32_file_loads_from_map_onnx(tiny_config, tmp_path):
    # --calibration-places 0 (and every export before the int8 map branch): map.onnx is float.
    run, directory = tmp_path / "run", tmp_path / "models"
    train(tiny_config, run)
    export.main(["--run", str(run), "--out", str(directory), "--calibration-places", "0"])
    assert not (directory / export.MAP_FP32).exists()
    batch = training_batch(tiny_config, seed=3)
    model = EmbeddingModel.build(tiny_config)
    assert load_export(model, directory, batch["images"], batch["maps"]) == []
    model.eval()
    session = onnxruntime.InferenceSession(str(directory / "map.onnx"), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        np.testing.assert_allclose(model.map(batch["maps"]).numpy(),
                                   session.run(None, {"map": batch["maps"].numpy()})[0], atol=1e-4)


def test_an_int8_map_branch_without_its_float_file_is_refused_with_a_reason(exported):
    config, directory = exported
    (directory / export.MAP_FP32).unlink()
    batch = training_batch(config, seed=0)
    with pytest.raises(ValueError, match=r"map.onnx: Conv .* has no float weight \(a quantised branch"):
        load_export(EmbeddingModel.build(config), directory, batch["images"], batch["maps"])
