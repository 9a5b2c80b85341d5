import onnx
import torch

from train.embedding import export
from train.embedding.model import EmbeddingModel
from train.embedding.quantise import distance_change, quantise_branch
from train.training.onnx_io import export_branch, read_metadata


def float_map_branch(config, path):
    torch.manual_seed(0)
    model = EmbeddingModel.build(config).eval()
    export_branch(model.map, "map", config["data"]["input_px"], path,
                  export.branch_metadata("map", config, "0123456789abcdef"))
    return model


def test_the_int8_branch_keeps_the_metadata_and_moves_z_a_little(tiny_config, tmp_path):
    source, target = tmp_path / "map_fp32.onnx", tmp_path / "map.onnx"
    model = float_map_branch(tiny_config, source)
    images, maps = export.place_views(tiny_config, "val", 16, seed=3)
    quantise_branch(source, target, "map", export.place_views(tiny_config, "train", 16, seed=1)[1])
    assert {"QuantizeLinear", "DequantizeLinear"} <= {node.op_type for node in onnx.load(str(target)).graph.node}
    assert {k: v for k, v in read_metadata(target).items() if k.startswith("aerloc.")} == read_metadata(source)
    with torch.no_grad():
        image_descriptors = model.image(images).numpy()
    float_descriptors, int8_descriptors = (export.onnx_descriptors(path, "map", maps) for path in (source, target))
    change = distance_change(image_descriptors, float_descriptors, int8_descriptors)
    # Quantised, so not the float branch; calibrated on crops like these, so not far from it
    # either (descriptors lie on a sphere of radius 32: z spans 0–64).
    assert 0 < change["dz_median"] <= change["dz_p90"] <= change["dz_max"] < 4
    assert distance_change(image_descriptors, float_descriptors, float_descriptors) == \
        {"dz_median": 0.0, "dz_p90": 0.0, "dz_max": 0.0}


def test_the_int8_branch_is_a_function_of_the_float_branch_and_the_crops(tiny_config, tmp_path):
    source = tmp_path / "map_fp32.onnx"
    float_map_branch(tiny_config, source)
    crops = export.place_views(tiny_config, "train", 16, seed=1)[1]
    quantise_branch(source, tmp_path / "a.onnx", "map", crops)
    quantise_branch(source, tmp_path / "b.onnx", "map", crops)
    quantise_branch(source, tmp_path / "c.onnx", "map", crops[:8] * 0.5)
    assert (tmp_path / "a.onnx").read_bytes() == (tmp_path / "b.onnx").read_bytes()
    assert (tmp_path / "a.onnx").read_bytes() != (tmp_path / "c.onnx").read_bytes()
