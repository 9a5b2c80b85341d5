import json

import pytest

from train.core.config import merge, save_config
from train.training import bench_throughput
from train.training.trainer import Trainer


def test_benchmark_times_the_training_step_of_each_config(tiny_config, tmp_path, monkeypatch, capsys):
    small = save_config(tiny_config, tmp_path / "small")
    big = save_config(merge(tiny_config, {"data": {"locations": 6, "distinct_tiles": False}}),
                      tmp_path / "big")  # 6 locations on the 4 synthetic tiles
    calls = []
    real_step = Trainer.step
    monkeypatch.setattr(Trainer, "step", lambda self: calls.append(self.pairs_per_step) or real_step(self))
    out = tmp_path / "bench.json"
    bench_throughput.main(["--configs", str(small), str(big), "--warmup", "1", "--steps", "3", "--min-seconds", "0",
                           "--json", str(out)])
    assert calls == [8] * 4 + [12] * 4          # warm-up + timed steps, locations × views pairs
    printed = capsys.readouterr().out
    assert "pairs/s" in printed and f"ratio {small} / {big}:" in printed
    result = json.loads(out.read_text())
    small_r, big_r = result["results"][str(small)], result["results"][str(big)]
    assert small_r["pairs_per_step"] == 8 and big_r["pairs_per_step"] == 12
    for r in (small_r, big_r):
        assert r["pairs_per_s"] == pytest.approx(r["pairs_per_step"] / r["seconds_per_step_mean"])
    assert result["ratios_to_first"][str(big)] == pytest.approx(small_r["pairs_per_s"] / big_r["pairs_per_s"])


def test_benchmark_rejects_a_missing_config():
    with pytest.raises(SystemExit, match="config .*nope.yaml not found"):
        bench_throughput.main(["--configs", "nope"])
