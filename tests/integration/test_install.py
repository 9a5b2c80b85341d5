"""`cmake --install` (issue 17): the installed tree is complete, and the installed node runs from
it with the installed models, away from the checkout."""
import json
import os
import re
import shutil
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
STEPS = 8


def test_installed_node_runs_from_the_prefix(executable, tmp_path):
    build = executable("aerloc_node").parent  # $AERLOC_BUILD
    prefix = tmp_path / "prefix"
    subprocess.run(["cmake", "--install", str(build), "--prefix", str(prefix)], check=True, capture_output=True,
                   timeout=300)
    messages = sorted(path.stem for path in (REPO_ROOT / "lcm_types").glob("*.lcm"))
    for tool in ("aerloc_node", "aerloc_grid_query", "aerloc_embed"):
        assert os.access(prefix / "bin" / tool, os.X_OK), tool
    shipped = sorted(path.name for path in (REPO_ROOT / "models").iterdir() if path.suffix in (".onnx", ".yaml"))
    assert sorted(path.name for path in (prefix / "models").iterdir() if path.name != "README.md") == shipped
    assert (prefix / "models" / "README.md").is_file()  # the model card travels with the models
    assert sorted(path.stem for path in (prefix / "share" / "aerloc" / "lcm_types").glob("*.lcm")) == messages
    assert sorted(path.stem for path in (prefix / "include" / "aerloc").glob("*.hpp")) == messages
    bindings = prefix / "lib" / "aerloc" / "python"
    assert sorted(path.stem for path in (bindings / "aerloc").glob("*_t.py")) == messages

    # Away from the checkout: a working directory with nothing in it but a grid and a flight.
    work = tmp_path / "companion"
    work.mkdir()
    shutil.copy(REPO_ROOT / "demo" / "grid.bin", work / "area.bin")
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"))
    subprocess.run([sys.executable, "-m", "train.simulate", "--area", str(REPO_ROOT / "demo"), "--steps", str(STEPS),
                    "--truth", str(work / "truth.csv"), "--log-out", str(work / "flight.lcmlog")],
                   check=True, env=env, timeout=300)
    node = prefix / "bin" / "aerloc_node"
    usage = subprocess.run([str(node), "--help"], capture_output=True, text=True, cwd=work, timeout=60)
    assert usage.returncode == 0 and "--grid FILE" in usage.stdout + usage.stderr
    run = subprocess.run([str(node), "--grid", "area.bin", "--log-in", "flight.lcmlog", "--log-out", "poses.lcmlog"],
                         capture_output=True, text=True, cwd=work, timeout=300)
    assert run.returncode == 0, run.stderr
    assert f"model {node.parent}/../models/image.onnx" in run.stderr  # the installed model, not the checkout's

    # The installed Python bindings decode what the installed node wrote (no build tree on the path).
    decode = ("import math, sys, lcm, aerloc\n"
              "poses = [aerloc.pose_t.decode(e.data) for e in lcm.EventLog('poses.lcmlog', 'r') if e.channel == 'AERLOC_POSE']\n"
              "print(len(poses), all(math.isfinite(p.x) and math.isfinite(p.y) for p in poses), poses[-1].utime,\n"
              "      aerloc.__file__)\n")
    result = subprocess.run([sys.executable, "-c", decode], capture_output=True, text=True, cwd=work, timeout=60,
                            env=dict(os.environ, PYTHONPATH=str(bindings)))
    assert result.returncode == 0, result.stderr
    count, finite, last_utime, module = result.stdout.split()
    assert int(count) == STEPS and finite == "True" and Path(module).is_relative_to(bindings)

    # The Python package as pip installs it (not the checkout's): its live view, with its page as
    # package data, replays what the installed node wrote.
    site, source = tmp_path / "site", tmp_path / "python"
    # From a copy: setuptools builds in the source tree, and the checkout stays as it was.
    shutil.copytree(REPO_ROOT / "python", source, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build"))
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target",
                    str(site), str(source)], check=True, capture_output=True, timeout=300)
    view = subprocess.Popen([sys.executable, str(site / "bin" / "aerloc_view"), "--area", str(REPO_ROOT / "demo"),
                             "--log-in", "poses.lcmlog", "--speed", "0", "--host", "127.0.0.1", "--port", "0"],
                            cwd=work, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONPATH=f"{site}{os.pathsep}{bindings}"))
    try:
        # The serving line, after whatever the imports may warn about first (one line each).
        lines, url = [], None
        while url is None and len(lines) < 50:
            lines.append(view.stderr.readline())
            if not lines[-1]:
                break  # the view exited
            url = re.search(r"http://localhost:(\d+)/", lines[-1])
        assert url, "".join(lines)
        base = f"http://127.0.0.1:{url.group(1)}/"
        with urllib.request.urlopen(base, timeout=30) as page:
            assert b'<canvas id="canvas">' in page.read()
        deadline = time.monotonic() + 120
        while True:  # the log is replayed at once; a loaded machine may still take a moment
            with urllib.request.urlopen(base + "state.json", timeout=30) as response:
                pose = json.load(response)["pose"]
            if pose is not None and pose["utime"] == int(last_utime):
                break
            assert time.monotonic() < deadline, f"the installed view did not replay the log: {pose}"
            time.sleep(0.1)
    finally:
        view.terminate()
        view.wait(timeout=30)
