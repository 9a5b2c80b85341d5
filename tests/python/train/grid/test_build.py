import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import onnx
import pytest
import rasterio
from PIL import Image
from rasterio.transform import from_origin

from train.core.geometry import render_views
from train.core.raster import is_metric, parse_crs, raster_tensor, utm_zone
from train.grid import build as grid_tool
from train.grid.build import ChunkStore, MapModel, compute_grid, main, node_lattice, sha256
from train.grid.format import read_grid

AREA_DIR = Path(__file__).resolve().parents[4] / "demo"

def test_node_lattice_is_centred():
    assert node_lattice(100.0, 30.0) == (4, 5.0)
    assert node_lattice(90.0, 30.0) == (4, 0.0)


def test_grid_holds_the_map_branch_descriptor_of_every_node_and_orientation(models, demo_map):
    model = MapModel.load(models / "map.onnx")
    grid = compute_grid(demo_map, model, spacing=200.0, orientations=8, progress=False)
    assert grid.descriptors.shape == (9, 9, 8, 16)
    raster, transform = raster_tensor(demo_map.image, demo_map.transform, 4)  # 115.2 m / 32 px ≈ 4 × 0.9 m
    for i, j, k in [(0, 0, 0), (4, 7, 3), (8, 8, 7)]:
        x, y = grid.node_position(i, j)
        view = render_views(raster, transform, x, y, k * 2 * math.pi / 8, 115.2, 32)
        # The grid renders each node from its own window of the raster, whose sampling
        # coordinates round differently in float32 (the whole raster's are the coarser):
        # far below the int8 step of 0.25 or float16's 0.008 at this size.
        np.testing.assert_allclose(grid.descriptors[j, i, k], model.describe(view.numpy())[0], atol=1e-3)
    assert np.linalg.norm(grid.descriptors, axis=-1) == pytest.approx(32.0, abs=1e-3)
    assert grid.model_hash == sha256(models / "map.onnx")


@pytest.mark.parametrize("orientations,described", [(8, 2), (6, 6)])
def test_a_model_that_turns_with_the_map_describes_a_quarter_of_the_orientations(
        turning_models, demo_map, monkeypatch, orientations, described):
    """Θ divisible by 4: the first Θ/4 yaws are described and turned into the rest, which must
    be what describing every yaw gives; otherwise every yaw is described."""
    model = MapModel.load(turning_models / "map.onnx")
    assert model.quarter_turns is not None
    views = []
    monkeypatch.setattr(MapModel, "describe", lambda self, batch: views.append(len(batch)) or
                        self.session.run(None, {"map": batch})[0])
    grid = compute_grid(demo_map, model, spacing=400.0, orientations=orientations, progress=False)
    assert sum(views) == grid.width * grid.height * described
    raster, transform = raster_tensor(demo_map.image, demo_map.transform, 4)
    for i, j, k in [(0, 0, orientations - 1), (2, 3, orientations // 2), (4, 4, 1)]:
        x, y = grid.node_position(i, j)
        view = render_views(raster, transform, x, y, k * 2 * math.pi / orientations, 115.2, 32)
        np.testing.assert_allclose(grid.descriptors[j, i, k], model.describe(view.numpy())[0], atol=1e-3)


@pytest.mark.parametrize("dtype, bits", [("float16", 16), ("int4", 4)])
def test_tool_writes_a_grid_with_the_model_hash(models, tmp_path, capsys, dtype, bits):
    out = tmp_path / "grid.bin"
    assert main(["--area", str(AREA_DIR), "--models", str(models), "--spacing", "400", "--out", str(out),
                 "--dtype", dtype]) == 0
    grid = read_grid(out)
    assert grid.crs == "EPSG:32618" and len(grid.model_hash) == 64 and grid.descriptors.shape[1:] == (5, 16, 16)  # default: 16 orientations
    assert out.stat().st_size == 512 + grid.descriptors.size * bits // 8
    assert "crops/s" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.bin"]  # the chunks are gone


def test_an_interrupted_run_resumes_from_its_chunks(models, demo_map, tmp_path, monkeypatch):
    model = MapModel.load(models / "map.onnx")
    job = {"model_sha256": model.sha256, "spacing": 400.0}
    full = compute_grid(demo_map, model, 400.0, 8, progress=False)
    chunks = ChunkStore(tmp_path / "g.partial", job)
    computed = []
    real = grid_tool.describe_rows

    def interrupted(*args):
        if computed:
            raise KeyboardInterrupt  # the second chunk never finishes
        computed.append(args[3])
        return real(*args)

    monkeypatch.setattr(grid_tool, "describe_rows", interrupted)
    with pytest.raises(KeyboardInterrupt):
        compute_grid(demo_map, model, 400.0, 8, chunks, rows_per_chunk=2, progress=False)
    assert [p.name for p in sorted((tmp_path / "g.partial").glob("rows_*.npy"))] == ["rows_00000.npy"]

    computed.clear()
    monkeypatch.setattr(grid_tool, "describe_rows", lambda *args: computed.append(args[3]) or real(*args))
    store = ChunkStore(tmp_path / "g.partial", job)
    resumed = compute_grid(demo_map, model, 400.0, 8, store, rows_per_chunk=2, progress=False)
    assert computed == [range(2, 4), range(4, 5)]  # only the unfinished rows
    assert store.reused_nodes == 2 * resumed.width
    np.testing.assert_array_equal(resumed.descriptors, full.descriptors)  # chunking changes nothing
    # Chunks of another job (another spacing here) are discarded, not mixed in.
    ChunkStore(tmp_path / "g.partial", {**job, "spacing": 200.0})
    assert not list((tmp_path / "g.partial").glob("rows_*.npy"))


def test_interrupting_the_tool_keeps_the_chunks_and_says_how_to_resume(models, tmp_path, monkeypatch, capsys):
    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(grid_tool, "describe_rows", interrupted)
    out = tmp_path / "grid.bin"
    assert main(["--area", str(AREA_DIR), "--models", str(models), "--spacing", "400", "--out", str(out)]) == 130
    assert "run the same command again to resume" in capsys.readouterr().err
    assert not out.exists() and (tmp_path / "grid.bin.partial" / "job.yaml").is_file()


def write_geotiff(path, image, x0, y0, gsd, crs="EPSG:32618"):
    with rasterio.open(path, "w", driver="GTiff", width=image.shape[1], height=image.shape[0], count=3,
                       dtype="uint8", crs=crs, transform=from_origin(x0, y0, gsd, gsd)) as dataset:
        dataset.write(np.moveaxis(image, -1, 0))


def test_geotiff_and_world_file_inputs_give_the_area_grid(models, demo_map, tmp_path):
    reference = tmp_path / "area.bin"
    assert main(["--area", str(AREA_DIR), "--models", str(models), "--spacing", "400", "--out", str(reference)]) == 0
    tif = tmp_path / "map.tif"
    write_geotiff(tif, demo_map.image, demo_map.transform.x0, demo_map.transform.y0, demo_map.transform.gsd)
    assert main(["--map", str(tif), "--models", str(models), "--spacing", "400", "--out", str(tmp_path / "tif.bin")]) == 0
    # PNG + world file (pixel-centre convention: the first line's coordinates are pixel (0, 0)'s centre)
    png = tmp_path / "map.png"
    Image.fromarray(demo_map.image).save(png)
    t = demo_map.transform
    png.with_suffix(".pgw").write_text(f"{t.gsd}\n0\n0\n{-t.gsd}\n{t.x0 + t.gsd / 2}\n{t.y0 - t.gsd / 2}\n")
    assert main(["--map", str(png), "--crs", "EPSG:32618", "--models", str(models), "--spacing", "400",
                 "--out", str(tmp_path / "png.bin")]) == 0
    expected = read_grid(reference)
    for name in ("tif.bin", "png.bin"):
        grid = read_grid(tmp_path / name)
        assert grid.origin == pytest.approx(expected.origin) and (grid.spacing, grid.crs) == (400.0, "EPSG:32618")
        np.testing.assert_array_equal(grid.descriptors, expected.descriptors)


@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_text("not an image"), "not a raster"),
    (lambda p: Image.new("RGB", (64, 64)).save(p, format="PNG"), "no georeference"),
])
def test_bad_rasters_are_one_line_errors(models, tmp_path, capsys, make, message):
    path = tmp_path / "map.png"
    make(path)
    assert main(["--map", str(path), "--models", str(models), "--out", str(tmp_path / "g.bin")]) == 1
    assert message in capsys.readouterr().err
    assert not (tmp_path / "g.bin").exists()


def test_missing_crs_is_asked_for(models, tmp_path, capsys):
    path = tmp_path / "map.tif"
    write_geotiff(path, np.zeros((64, 64, 3), np.uint8), 1000.0, 2000.0, 1.0, crs=None)
    assert main(["--map", str(path), "--models", str(models), "--out", str(tmp_path / "g.bin")]) == 1
    assert "pass --crs" in capsys.readouterr().err


def test_missing_model_is_a_one_line_error(tmp_path, capsys):
    assert main(["--area", str(AREA_DIR), "--models", str(tmp_path), "--out", str(tmp_path / "g.bin")]) == 1
    assert "no map model" in capsys.readouterr().err
    assert not (tmp_path / "g.bin").exists()


def test_a_model_without_metadata_is_refused(tmp_path, capsys, models):
    bare = onnx.load(str(models / "map.onnx"))
    del bare.metadata_props[:]
    onnx.save(bare, str(tmp_path / "map.onnx"))
    assert main(["--area", str(AREA_DIR), "--models", str(tmp_path), "--out", str(tmp_path / "g.bin")]) == 1
    assert "ONNX metadata" in capsys.readouterr().err


def test_shipped_demo_grid_was_made_by_the_shipped_map_model():
    # A retrained model without a recomputed grid would localise against stale descriptors.
    models = AREA_DIR.parent / "models"
    grid = read_grid(AREA_DIR / "grid.bin")
    assert grid.model_hash == sha256(models / "map.onnx")
    model = MapModel.load(models / "map.onnx")
    assert (grid.footprint_m, grid.input_px) == (model.footprint_m, model.input_px)


def geographic_copy(demo_map, path, crs="EPSG:4326"):
    """The demo map reprojected by GDAL into ``crs``: a GeoTIFF in degrees of the same ground."""
    from rasterio.enums import Resampling
    from rasterio.warp import calculate_default_transform, reproject

    t = demo_map.transform
    height, width = demo_map.image.shape[:2]
    source = from_origin(t.x0, t.y0, t.gsd, t.gsd)
    bounds = (t.x0, t.y0 - height * t.gsd, t.x0 + width * t.gsd, t.y0)
    transform, out_width, out_height = calculate_default_transform("EPSG:32618", crs, width, height, *bounds)
    out = np.zeros((3, out_height, out_width), np.uint8)
    reproject(np.moveaxis(demo_map.image, -1, 0), out, src_transform=source, src_crs="EPSG:32618",
              dst_transform=transform, dst_crs=crs, resampling=Resampling.bilinear)
    with rasterio.open(path, "w", driver="GTiff", width=out_width, height=out_height, count=3, dtype="uint8",
                       crs=crs, transform=transform) as dataset:
        dataset.write(out)
    return path


def test_a_map_in_degrees_is_reprojected_to_the_utm_zone_of_its_centre(models, demo_map, tmp_path, capsys):
    """The issue's case: a GeoTIFF in EPSG:4326 used to become a 1×1 grid in "metres"."""
    reference = tmp_path / "utm.bin"
    assert main(["--area", str(AREA_DIR), "--models", str(models), "--spacing", "200", "--out", str(reference)]) == 0
    tif = geographic_copy(demo_map, tmp_path / "degrees.tif")
    assert main(["--map", str(tif), "--models", str(models), "--spacing", "200", "--out", str(tmp_path / "g.bin")]) == 0
    assert "is in EPSG:4326, not metres: reprojected to EPSG:32618" in capsys.readouterr().err
    grid, expected = read_grid(tmp_path / "g.bin"), read_grid(reference)
    assert grid.crs == "EPSG:32618" and grid.spacing == 200.0
    # The same ground: the degrees raster's bounding box is a little larger than the UTM square.
    assert abs(grid.width - expected.width) <= 1 and abs(grid.height - expected.height) <= 1
    assert grid.origin == pytest.approx(expected.origin, abs=200.0)


def test_is_metric_and_utm_zone():
    assert is_metric(parse_crs("EPSG:32618")) and not is_metric(parse_crs("EPSG:4326"))
    assert not is_metric(parse_crs("EPSG:2263"))  # New York State Plane, US feet: reprojected too
    assert utm_zone(-74.0, 40.7) == "EPSG:32618" and utm_zone(151.2, -33.9) == "EPSG:32756"
    assert utm_zone(180.0, 0.0) == "EPSG:32660"


def test_a_bad_crs_is_refused_before_any_work(tmp_path, capsys):
    # No model in tmp_path: the CRS is judged before the model is even looked for.
    assert main(["--map", str(tmp_path / "none.tif"), "--crs", "NOT_A_CRS", "--models", str(tmp_path),
                 "--out", str(tmp_path / "g.bin")]) == 1
    err = capsys.readouterr().err
    assert "CRS 'NOT_A_CRS' is not one PROJ knows" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "g.bin").exists()


def test_a_crs_that_does_not_describe_the_coordinates_is_refused(models, demo_map, tmp_path, capsys):
    """The issue's case: --crs EPSG:4326 on a UTM raster made the node publish latitude 4 506 560°."""
    tif = tmp_path / "utm.tif"
    write_geotiff(tif, demo_map.image, demo_map.transform.x0, demo_map.transform.y0, demo_map.transform.gsd)
    assert main(["--map", str(tif), "--crs", "EPSG:4326", "--models", str(models), "--out", str(tmp_path / "g.bin")]) == 1
    assert "are not coordinates in EPSG:4326 (wrong --crs?)" in capsys.readouterr().err
    assert not (tmp_path / "g.bin").exists()


@pytest.mark.parametrize("pixels, gsd, spacing, words", [
    (64, 1.0, 10.0, "smaller than the model's 115.2 m footprint"),
    (200, 1.0, 250.0, "that is 1×1 nodes, a grid needs at least 2×2"),
    (200, 1.0, 0.5, "finer than the map's 1 m pixels"),
])
def test_grids_out_of_proportion_to_the_map_are_refused(models, tmp_path, capsys, pixels, gsd, spacing, words):
    tif = tmp_path / "map.tif"
    write_geotiff(tif, np.zeros((pixels, pixels, 3), np.uint8), 583000.0, 4507000.0, gsd)
    assert main(["--map", str(tif), "--models", str(models), "--spacing", str(spacing),
                 "--out", str(tmp_path / "g.bin")]) == 1
    assert words in capsys.readouterr().err
    assert not (tmp_path / "g.bin").exists()


def test_an_output_that_would_destroy_an_input_or_a_link_is_refused(models, demo_map, tmp_path, capsys):
    tif = tmp_path / "map.tif"
    write_geotiff(tif, demo_map.image, demo_map.transform.x0, demo_map.transform.y0, demo_map.transform.gsd)
    before = tif.read_bytes()
    assert main(["--map", str(tif), "--models", str(models), "--out", str(tif)]) == 1
    assert "is the same file as the input" in capsys.readouterr().err
    assert tif.read_bytes() == before
    (tmp_path / "link.bin").symlink_to(tmp_path / "elsewhere.bin")
    assert main(["--map", str(tif), "--models", str(models), "--out", str(tmp_path / "link.bin")]) == 1
    assert "exists and is a symbolic link" in capsys.readouterr().err


def test_sigint_while_computing_is_one_line_and_keeps_the_chunks(models, tmp_path):
    out = tmp_path / "grid.bin"
    python_dir = AREA_DIR.parent / "python"
    tool = subprocess.Popen([sys.executable, "-m", "train.grid", "--area", str(AREA_DIR), "--models", str(models),
                             "--spacing", "10", "--out", str(out)], cwd=python_dir, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (tmp_path / "grid.bin.partial" / "job.yaml").is_file() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        tool.send_signal(signal.SIGINT)
        stderr = tool.communicate(timeout=60)[1]
    finally:
        tool.kill()
    assert tool.returncode == 130, stderr
    assert "Traceback" not in stderr and "run the same command again to resume" in stderr
    assert not out.exists()
