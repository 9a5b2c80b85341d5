"""train.evaluation.flights.config: eval configs refused with one-line errors, grid specs around
the flight area, priors, and the variant subsets of staged runs."""
import pytest
import yaml

from tests.python.train.evaluation.flights.conftest import REPO_ROOT, write_config
from train.evaluation.flights.config import ConfigError, load_eval_config, select_variants
from train.evaluation.flights.plan import plan


@pytest.mark.parametrize("config, words", [
    ({"areas": []}, "no areas"),
    ({"areas": [{"dir": "demo"}], "particles": 5}, "unknown keys particles"),
    ({"areas": [{"dir": "demo", "variants": {"fog": 5}}]}, "unknown appearance variant 'fog'"),
    ({"areas": [{"dir": "demo", "grid": "nowhere.bin"}]}, "grid not found"),
    ({"areas": [{"dir": "nowhere"}]}, "area.yaml missing"),
    ({"areas": [{"dir": "demo"}, {"dir": "demo"}]}, "appears twice"),
    ({"areas": [{"dir": "demo", "spec": "demo/spec.yaml"}]}, "either a spec"),
    ({"areas": [{"dir": "demo"}], "length_km": [3, 1]}, "length_km"),
    ({"areas": [{"dir": "demo"}], "teleport": {"at": 0.5}}, "teleport takes"),
    ({"areas": [{"dir": "demo"}], "teleport": {"at_fraction": 1.5}}, "at_fraction"),
    ({"areas": [{"dir": "demo"}], "teleport": {"distance_m": [3000, 2000]}}, "distance_m"),
    ({"areas": [{"dir": "demo"}], "camera": {"footprint_m": 115.2}}, "ideal camera takes footprint_m and image_px"),
    ({"areas": [{"dir": "demo"}], "camera": {"model": "fisheye"}}, "ideal or pinhole"),
    ({"areas": [{"dir": "demo"}], "camera": {"model": "pinhole", "width": 640, "fov_deg": 60, "zoom": 2}},
     "unknown keys zoom; missing height, altitude_m"),
    ({"areas": [{"dir": "demo", "variants": {"wide": {"camera": {
        "model": "pinhole", "width": 640, "height": 480, "fov_deg": 200, "altitude_m": 100}}}}]}, "variant wide: .*fov_deg"),
    ({"areas": [{"dir": "demo"}], "camera": {"model": "pinhole", "width": 640, "height": 480, "fov_deg": 60,
                                             "altitude_m": 100, "attitude_input": "yes"}}, "attitude_input"),
    ({"areas": [{"dir": "demo"}], "camera": {"model": "pinhole", "width": 640, "height": 480, "fov_deg": 60,
                                             "altitude_m": -5}}, "altitude_m > 0"),
])
def test_bad_configs_are_rejected(tmp_path, config, words):
    with pytest.raises(ConfigError, match=words):
        load_eval_config(write_config(tmp_path, **config))


def test_training_tiles_are_refused(tmp_path):
    spec = yaml.safe_load((REPO_ROOT / "demo" / "spec.yaml").read_text())
    spec["tiles"] = ["train/1.jpg"] + spec["tiles"][1:]
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    with pytest.raises(ConfigError, match="val tiles only"):
        load_eval_config(write_config(tmp_path, areas=[{"spec": str(tmp_path / "spec.yaml")}]))
    # A tuning run takes train tiles only: the same mixed area is refused there too.
    with pytest.raises(ConfigError, match="tuning areas take train tiles only, not val/11.jpg"):
        load_eval_config(write_config(tmp_path, split="train", areas=[{"spec": str(tmp_path / "spec.yaml")}]))
    with pytest.raises(ConfigError, match="split is val .* or train"):
        load_eval_config(write_config(tmp_path, split="test", areas=[{"spec": str(tmp_path / "spec.yaml")}]))


def test_the_tuning_configs_fly_train_tiles_only():
    configs = REPO_ROOT / "python" / "train" / "configs" / "eval"
    for name in ("tune_flights.yaml", "tune_kidnapped.yaml"):
        config = load_eval_config(configs / name)
        spec = yaml.safe_load((REPO_ROOT / config["areas"][0]["spec"]).read_text())
        assert config["split"] == "train" and all(tile.startswith("train/") for tile in spec["tiles"])
    paper = load_eval_config(configs / "paper.yaml")
    assert paper["split"] == "val"


def test_a_subset_of_the_variants_flies_the_same_trajectories_as_the_whole_config():
    config = load_eval_config(REPO_ROOT / "python" / "train" / "configs" / "eval" / "cameras.yaml")
    whole = plan(config)
    select_variants(config, ["tilt_0", "tilt_20_attitude"])
    jobs = plan(config)
    assert {job["variant"] for job in jobs} == {"tilt_0", "tilt_20_attitude"} and len(jobs) == 20
    assert all(job in whole for job in jobs)  # same ids, seeds and lengths: a staged run resumes the whole one
    config = load_eval_config(REPO_ROOT / "python" / "train" / "configs" / "eval" / "cameras.yaml")
    select_variants(config, ["none", "blur_4px"])
    assert {job["variant"] for job in plan(config)} == {"none", "blur_4px"}
    with pytest.raises(ConfigError, match="not in the config: tilt_90"):
        select_variants(config, ["tilt_90"])


def test_a_grid_spec_is_a_larger_map_around_the_flight_area(tmp_path):
    # large_area_1000.yaml flies large_area.yaml's trajectories over the same area, with the grid
    # of the 1,000 km² map around it.
    configs = REPO_ROOT / "python" / "train" / "configs" / "eval"
    large, around = (load_eval_config(configs / name) for name in ("large_area.yaml", "large_area_1000.yaml"))
    assert plan(around) == plan(large) and around["areas"][0]["grid_spec"].endswith("val_1000.yaml")
    flight = yaml.safe_load((REPO_ROOT / "demo" / "spec.yaml").read_text())
    (tmp_path / "flight.yaml").write_text(yaml.safe_dump(flight))
    tile_m = 600 * flight["gsd"]

    def config_with(**grid_changes):
        grid = {**flight, "name": "around", **grid_changes}
        (tmp_path / "grid.yaml").write_text(yaml.safe_dump(grid))
        return write_config(tmp_path, areas=[{"spec": str(tmp_path / "flight.yaml"),
                                              "grid_spec": str(tmp_path / "grid.yaml")}])

    x0, y0 = flight["origin"]
    load_eval_config(config_with())  # the same ground is inside itself
    with pytest.raises(ConfigError, match="not inside grid_spec"):
        load_eval_config(config_with(origin=[x0 + tile_m, y0]))
    with pytest.raises(ConfigError, match="EPSG:32617"):
        load_eval_config(config_with(crs="EPSG:32617"))
    with pytest.raises(ConfigError, match="val tiles only"):
        load_eval_config(config_with(tiles=["train/1.jpg", *flight["tiles"][1:]]))
    with pytest.raises(ConfigError, match="grid_spec not found"):
        load_eval_config(write_config(tmp_path, areas=[{"spec": str(tmp_path / "flight.yaml"),
                                                        "grid_spec": str(tmp_path / "nowhere.yaml")}]))


def test_the_prior_config_starts_the_same_flights_from_discs_of_three_radii_and_with_a_compass(tmp_path):
    configs = REPO_ROOT / "python" / "train" / "configs" / "eval"
    prior, large = (load_eval_config(configs / name) for name in ("large_area_prior.yaml", "large_area.yaml"))
    jobs = plan(prior)
    priors = {job["variant"]: job["prior"] for job in jobs}
    assert priors == {"none": None, "prior_250m": {"radius_m": 250, "yaw_sigma_deg": None},
                      "prior_1km": {"radius_m": 1000, "yaw_sigma_deg": None},
                      "prior_1km_heading": {"radius_m": 1000, "yaw_sigma_deg": 10},
                      "prior_5km": {"radius_m": 5000, "yaw_sigma_deg": None},
                      "prior_1km_compass": {"radius_m": 1000, "yaw_sigma_deg": None}, "compass": None}
    headings = {job["variant"]: job["heading"] for job in jobs}
    assert headings["compass"] == headings["prior_1km_compass"] == {"sigma_deg": 10}
    assert all(headings[name] is None for name in ("none", "prior_250m", "prior_1km", "prior_1km_heading", "prior_5km"))
    assert all(job["operations"] == "none" for job in jobs)  # the base imagery
    flights = {(job["index"], job["seed"], job["length_m"]) for job in plan(large)}
    assert {(job["index"], job["seed"], job["length_m"]) for job in jobs} == flights
    with pytest.raises(ConfigError, match="prior_radius_m must be"):
        load_eval_config(write_config(tmp_path, areas=[{"dir": "demo", "variants": {"p": {"prior_radius_m": -1}}}]))
    with pytest.raises(ConfigError, match="go with a prior_radius_m"):
        load_eval_config(write_config(tmp_path, areas=[{"dir": "demo", "variants": {"p": {"prior_yaw_sigma_deg": 5}}}]))
    for bad in (0, -3, 120, "10"):
        with pytest.raises(ConfigError, match="heading_sigma_deg must be in"):
            load_eval_config(write_config(tmp_path, areas=[{"dir": "demo", "variants": {"h": {"heading_sigma_deg": bad}}}]))
