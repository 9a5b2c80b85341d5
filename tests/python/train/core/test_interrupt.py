"""train.core.interrupt: a tool interrupted at any moment of main ends with one line and 128 + N,
whatever it was doing (writing a file, waiting on a process pool of forked workers)."""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

PYTHON_DIR = Path(__file__).resolve().parents[4] / "python"

TOOL = textwrap.dedent("""
    import sys, time
    from concurrent.futures import ProcessPoolExecutor
    from pathlib import Path
    from train.core.atomic import atomic_path
    from train.core.interrupt import run_main

    def work(n):
        time.sleep(60)

    def main():
        out = Path(sys.argv[1])
        if sys.argv[2] == "pool":
            with ProcessPoolExecutor(2) as pool:
                print("ready", flush=True)
                list(pool.map(work, range(2)))
        with atomic_path(out) as tmp:
            tmp.write_text("half")
            print("ready", flush=True)
            time.sleep(60)
        return 0

    if __name__ == "__main__":
        run_main(main, "train.fake")
""")


@pytest.mark.parametrize("mode", ["write", "pool"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_is_one_line_and_128_plus_n(tmp_path, mode, signum):
    (tmp_path / "tool.py").write_text(TOOL)
    out = tmp_path / "result.txt"
    tool = subprocess.Popen([sys.executable, str(tmp_path / "tool.py"), str(out), mode], cwd=PYTHON_DIR,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={"PYTHONPATH": str(PYTHON_DIR)})
    try:
        assert tool.stdout.readline().strip() == "ready"
        time.sleep(0.3)  # the pool's workers are inside work()
        # Ctrl-C reaches the whole process group, workers included; SIGTERM only the tool.
        if signum == signal.SIGINT:
            os.killpg(tool.pid, signum)
        else:
            tool.send_signal(signum)
        stderr = tool.communicate(timeout=90)[1]
    finally:
        tool.kill()
    assert tool.returncode == 128 + signum
    assert stderr.strip() == f"train.fake: interrupted by {signal.Signals(signum).name}; no incomplete file was " \
                             "given its final name"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tool.py"]  # no result, no temporary
