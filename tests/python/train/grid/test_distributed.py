"""train.grid.distributed: the chunked grid build as tasks on a Dask cluster, byte for byte the single-process build."""
import dataclasses
import hashlib
import subprocess
import sys
import zlib
from pathlib import Path

import pytest
from distributed import LocalCluster

from train.grid import build as grid_tool
from train.grid import distributed as grid_distributed
from train.grid.build import GridSource, MapModel, describe_chunk, main
from train.sim.area import load_area

AREA_DIR = Path(__file__).resolve().parents[4] / "demo"


def build_sha256(models: Path, out: Path, *extra: str) -> str:
    # float32, so that the smallest difference in any descriptor changes the hash
    assert main(["--area", str(AREA_DIR), "--models", str(models), "--spacing", "200", "--orientations", "8",
                 "--dtype", "float32", "--out", str(out), *extra]) == 0
    return hashlib.sha256(out.read_bytes()).hexdigest()


def test_a_local_cluster_of_two_workers_writes_the_single_process_bytes(models, tmp_path, capsys):
    single = build_sha256(models, tmp_path / "single.bin")
    assert build_sha256(models, tmp_path / "two.bin", "--workers", "2") == single
    assert "on 2 Dask workers" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["single.bin", "two.bin"]  # no chunks left behind


def test_the_same_command_runs_on_a_cluster_by_address_and_resumes_a_local_run(models, tmp_path, monkeypatch):
    single = build_sha256(models, tmp_path / "single.bin")
    # Interrupted after its first chunk, a single-process run leaves that chunk; the cluster run
    # computes only the others and writes the same bytes.
    real = grid_tool.describe_rows
    done = []

    def interrupted(*args):
        if done:
            raise KeyboardInterrupt
        done.append(args[3])
        return real(*args)

    monkeypatch.setattr(grid_tool, "describe_rows", interrupted)
    out = tmp_path / "cluster.bin"
    assert main(["--area", str(AREA_DIR), "--models", str(models), "--spacing", "200", "--orientations", "8",
                 "--dtype", "float32", "--out", str(out)]) == 130
    monkeypatch.setattr(grid_tool, "describe_rows", real)
    # The command line itself, as a user runs it: under python -m the tool's module is __main__,
    # and the tasks must still name functions a worker can import.
    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster:
        tool = subprocess.run([sys.executable, "-m", "train.grid", "--area", str(AREA_DIR), "--models", str(models),
                               "--spacing", "200", "--orientations", "8", "--dtype", "float32", "--out", str(out),
                               "--cluster", cluster.scheduler_address], cwd=AREA_DIR.parent / "python",
                              capture_output=True, text=True, timeout=600)
    assert tool.returncode == 0, tool.stderr[-2000:]
    assert hashlib.sha256(out.read_bytes()).hexdigest() == single
    assert "on 1 Dask workers" in tool.stdout and "resumed after 36 nodes" in tool.stdout  # chunk 0: 4 rows of 9


def test_a_worker_whose_files_differ_from_the_clients_refuses(models, tmp_path):
    model = MapModel.load(models / "map.onnx")
    area = load_area(AREA_DIR)
    good = GridSource(AREA_DIR, None, None, models / "map.onnx", model.sha256, zlib.crc32(area.map.data), 200.0, 8, 1)
    assert describe_chunk(good, range(0, 1)).shape == (1, 9, 8, 16)
    with pytest.raises(ValueError, match="not the client's map model"):
        describe_chunk(dataclasses.replace(good, model_sha256="0" * 64), range(0, 1))
    with pytest.raises(ValueError, match="not the client's .crc32 differs"):
        describe_chunk(dataclasses.replace(good, raster_crc32=good.raster_crc32 ^ 1), range(0, 1))


def test_an_unreachable_scheduler_is_a_one_line_error(models, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(grid_distributed, "CONNECT_TIMEOUT_S", 1)
    out = tmp_path / "grid.bin"
    assert main(["--area", str(AREA_DIR), "--models", str(models), "--spacing", "400", "--out", str(out),
                 "--cluster", "tcp://127.0.0.1:9"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("train.grid: cannot reach the Dask scheduler at tcp://127.0.0.1:9") and "\n" not in err
    assert not out.exists()
    assert main(["--area", str(AREA_DIR), "--models", str(models), "--out", str(out), "--workers", "0"]) == 1
    assert "--workers 0: need at least 1" in capsys.readouterr().err
