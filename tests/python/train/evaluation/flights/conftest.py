"""Helpers of the flights harness's tests: an eval config on disk and a trajectory's result."""
import yaml

from tests.python.train.conftest import REPO_ROOT

PAPER_CONFIG = REPO_ROOT / "python" / "train" / "configs" / "eval" / "paper.yaml"


def write_config(tmp_path, **config):
    path = tmp_path / "eval.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def result(converged_step, rmse=40.0, yaw=4.0, steps=600, lock_delay=30):
    """One trajectory's metrics: the paper's first pass at converged_step, locked lock_delay later."""
    locked = converged_step + lock_delay if converged_step is not None else None
    return {"steps": steps, "distance_flown_m": 3000.0, "converged_step": converged_step,
            "stays_converged_step": locked, "rmse_m": rmse if converged_step is not None else None,
            "yaw_rmse_deg": yaw if converged_step is not None else None,
            "rmse_stays_m": rmse / 2 if locked is not None else None,
            "yaw_rmse_stays_deg": yaw / 2 if locked is not None else None,
            "loss_of_lock_fraction": 0.1 if locked is not None else None,
            "lost_fraction_after_convergence": 0.0 if converged_step is not None else None,
            "mean_error_m": 100.0, "final_error_m": 30.0, "vo_final_error_m": 80.0, "vo_drift_percent": 2.0,
            "vo_rmse_m": 50.0, "odometry_failures": 6, "embedding_median_rank": 0.01, "embedding_top1_percent": 0.5,
            "flag_wrong_fraction": 0.1, "mean_step_ms": 12.0}
