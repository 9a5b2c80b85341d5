import json

import pytest

from train.evaluation import lock_curves
from train.evaluation.evaluate import main


def write_run(directory, flights):
    (directory / "trajectories").mkdir(parents=True)
    for index, flight in enumerate(flights):
        result = {"id": f"a__{flight.get('variant', 'none')}__{index:03d}", "variant": "none", "steps": 800,
                  "stays_converged_step": None, **flight}
        (directory / "trajectories" / f"{result['id']}.json").write_text(json.dumps(result))


def test_locked_within_counts_locks_that_start_before_n():
    share = lock_curves.locked_within([0, 10, 250, None], 300)
    assert share[0] == 0 and share[1] == 0.25 and share[11] == 0.5 and share[250] == 0.5 and share[251] == 0.75
    assert share[300] == 0.75  # the flight that never locked never counts


def test_only_long_base_imagery_flights_count(tmp_path):
    write_run(tmp_path / "run", [{"stays_converged_step": 20}, {"stays_converged_step": 400},
                                 {"stays_converged_step": 5, "steps": 300},        # too short
                                 {"stays_converged_step": 5, "variant": "haze"},   # not base imagery
                                 {"error": "aerloc_node exit 1", "stays_converged_step": 5}, {}])
    assert sorted(lock_curves.lock_steps(tmp_path / "run", 600), key=lambda s: (s is None, s)) == [20, 400, None]
    assert lock_curves.lock_steps(tmp_path / "run", 600, "haze") == [5]  # a variant, when named


def test_the_command_writes_the_table_and_the_figure(tmp_path, capsys):
    write_run(tmp_path / "small", [{"stays_converged_step": 20}, {"stays_converged_step": 150}])
    write_run(tmp_path / "large", [{"stays_converged_step": 250}, {}, {}, {},
                                   {"variant": "prior_1km", "stays_converged_step": 12}])
    out = tmp_path / "published" / "lock_curves"
    with pytest.raises(SystemExit) as exit_:
        main(["lock-curves", "--run", f"26 km²={tmp_path / 'small'}", "--run", f"150 km²={tmp_path / 'large'}",
              "--run", f"150 km², prior={tmp_path / 'large'}@prior_1km", "--min-steps", "600", "--out", str(out)])
    assert exit_.value.code == 0
    table = out.with_suffix(".md").read_text()
    assert "| 26 km² | 2 | 50.0% | 50.0% | 100.0% | 100.0% | 100.0% |" in table
    assert "| 150 km² | 4 | 0.0% | 0.0% | 0.0% | 25.0% | 25.0% |" in table
    assert "| 150 km², prior | 1 | 100.0% | 100.0% | 100.0% | 100.0% | 100.0% |" in table
    assert out.with_suffix(".png").stat().st_size > 5_000


@pytest.mark.parametrize("arguments, words", [
    (["--run", "no-equals-sign"], "LABEL=DIRECTORY"),
    (["--run", "x={missing}"], "no trajectories"),
    (["--run", "x={short}"], "no flight of variant none of at least 600"),
    (["--run", "x={short}@"], "LABEL=DIRECTORY[@VARIANT]"),
    (["--run", "x={short}", "--min-steps", "100"], "at least 500"),
])
def test_bad_arguments_are_one_line_errors(tmp_path, capsys, arguments, words):
    write_run(tmp_path / "short", [{"steps": 100}])
    arguments = [a.format(missing=tmp_path / "missing", short=tmp_path / "short") for a in arguments]
    with pytest.raises(SystemExit) as exit_:
        main(["lock-curves", *arguments, "--out", str(tmp_path / "out")])
    message = str(exit_.value.code) if isinstance(exit_.value.code, str) else capsys.readouterr().err
    assert words in message and len(message.strip().splitlines()) <= 3
    assert not (tmp_path / "out.md").exists()
