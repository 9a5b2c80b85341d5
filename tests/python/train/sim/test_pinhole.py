import math

import cv2
import numpy as np
import pytest
import torch

from train.core.geometry import GeoTransform, render_views
from train.sim.pinhole import (PinholeCamera, attitude_walk, ned_from_camera, rectify_to_nadir, render_pinhole,
                               write_calibration)

GSD = 1.0
SIDE = 360


@pytest.fixture(scope="module")
def mosaic():
    """Smooth texture (blurred noise), so that two bilinear resamplings agree to a grey level or two."""
    noise = np.random.default_rng(0).uniform(0, 255, (SIDE, SIDE, 3)).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), 3.0)
    smooth = (smooth - smooth.mean()) / smooth.std() * 40 + 128
    return np.clip(smooth, 0, 255).astype(np.uint8)


TRANSFORM = GeoTransform(x0=1000.0, y0=5000.0, gsd=GSD)
CENTRE = (1000.0 + SIDE / 2 * GSD, 5000.0 - SIDE / 2 * GSD)


def test_nadir_render_equals_the_ideal_renderer(mosaic):
    camera = PinholeCamera.from_fov(64, 64, 60.0)
    footprint = 57.6
    altitude = camera.focal_px * footprint / 64  # the ideal frame's 0.9 m/px
    x, y, yaw = CENTRE[0] + 7.3, CENTRE[1] - 4.1, 0.7
    frame = render_pinhole(mosaic, TRANSFORM, camera, x, y, yaw, altitude)
    raster = torch.from_numpy(mosaic).permute(2, 0, 1).float()
    ideal = render_views(raster, TRANSFORM, x, y, yaw, footprint, 64)[0].permute(1, 2, 0).round().numpy()
    difference = np.abs(frame.astype(float) - ideal)
    assert difference.mean() < 0.6 and difference.max() <= 2


def test_roll_and_pitch_tilt_as_the_node_assumes():
    # Flying north, a belly camera's axis: roll > 0 (right wing down) turns the belly, and the
    # camera, to the left (west); pitch > 0 (nose up) turns it forward (north).
    axis = ned_from_camera(math.pi / 2, math.radians(10), 0.0) @ [0, 0, 1]
    assert axis[1] / axis[2] == pytest.approx(-math.tan(math.radians(10))) and abs(axis[0]) < 1e-12
    axis = ned_from_camera(math.pi / 2, 0.0, math.radians(10)) @ [0, 0, 1]
    assert axis[0] / axis[2] == pytest.approx(math.tan(math.radians(10))) and abs(axis[1]) < 1e-12
    # Image top towards the nose (north), image right towards the right wing (east).
    np.testing.assert_allclose(ned_from_camera(math.pi / 2, 0, 0) @ [0, -1, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(ned_from_camera(math.pi / 2, 0, 0) @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_the_nodes_rectification_undoes_a_tilted_render(mosaic):
    camera = PinholeCamera.from_fov(200, 150, 70.0)
    altitude, working_px, working_mpp = 100.0, 48, 1.0
    x, y, yaw = CENTRE[0] - 5.0, CENTRE[1] + 3.0, -2.1
    nadir_camera = PinholeCamera(working_px, working_px, altitude / working_mpp, altitude / working_mpp,
                                 working_px / 2 - 0.5, working_px / 2 - 0.5)
    nadir = render_pinhole(mosaic, TRANSFORM, nadir_camera, x, y, yaw, altitude).astype(float)
    for roll_deg, pitch_deg in ((8.0, -6.0), (-12.0, 10.0)):
        roll, pitch = math.radians(roll_deg), math.radians(pitch_deg)
        tilted = render_pinhole(mosaic, TRANSFORM, camera, x, y, yaw, altitude, roll, pitch)
        rectified = rectify_to_nadir(tilted, camera, roll, pitch, altitude / camera.focal_px, working_px, working_mpp)
        assert np.abs(rectified - nadir).mean() < 1.5
        # Rectified as if level (no attitude input), the frame is off by metres.
        level = rectify_to_nadir(tilted, camera, 0.0, 0.0, altitude / camera.focal_px, working_px, working_mpp)
        assert np.abs(level - nadir).mean() > 10


def test_a_distorted_render_undistorts_to_the_pinhole_one(mosaic):
    plain = PinholeCamera.from_fov(160, 120, 70.0)
    lens = PinholeCamera.from_fov(160, 120, 70.0, distortion=(-0.12, 0.02, 0.001, -0.0008, 0.0))
    pose = (CENTRE[0], CENTRE[1], 0.3, 80.0, math.radians(4), math.radians(-3))
    distorted = render_pinhole(mosaic, TRANSFORM, lens, *pose)
    reference = render_pinhole(mosaic, TRANSFORM, plain, *pose).astype(float)
    undistorted = cv2.undistort(distorted, lens.camera_matrix, lens.dist_coeffs).astype(float)
    inner = (slice(20, 100), slice(25, 135))  # barrel distortion: the undistorted corners lie outside the frame
    error = np.abs(undistorted[inner] - reference[inner]).mean()
    assert error < 1.0
    assert np.abs(distorted[inner].astype(float) - reference[inner]).mean() > 5 * error  # the lens does distort


def test_calibration_file_reads_back_with_opencv(tmp_path):
    camera = PinholeCamera.from_fov(1280, 720, 60.0, distortion=(-0.05, 0.01, 0.0, 0.0, 0.001))
    write_calibration(tmp_path / "camera.yaml", camera)
    assert (tmp_path / "camera.yaml").read_text().startswith("%YAML:1.0")
    storage = cv2.FileStorage(str(tmp_path / "camera.yaml"), cv2.FILE_STORAGE_READ)
    np.testing.assert_allclose(storage.getNode("camera_matrix").mat(), camera.camera_matrix)
    np.testing.assert_allclose(storage.getNode("distortion_coefficients").mat().ravel(), camera.distortion)
    assert (storage.getNode("image_width").real(), storage.getNode("image_height").real()) == (1280, 720)
    assert camera.cx == 639.5 and camera.fx == pytest.approx(640 / math.tan(math.radians(30)))


def test_motion_blur_smears_along_the_image_vertical(mosaic):
    camera = PinholeCamera.from_fov(64, 48, 60.0)
    sharp = render_pinhole(mosaic, TRANSFORM, camera, *CENTRE, 0.0, 60.0).astype(float)
    blurred = render_pinhole(mosaic, TRANSFORM, camera, *CENTRE, 0.0, 60.0, motion_blur_px=9).astype(float)
    assert np.abs(np.diff(blurred, axis=0)).mean() < 0.7 * np.abs(np.diff(sharp, axis=0)).mean()  # 0.58
    assert np.abs(np.diff(blurred, axis=1)).mean() > 0.8 * np.abs(np.diff(sharp, axis=1)).mean()  # 0.86


def test_attitude_walk_stays_within_its_bounds_and_is_seeded():
    roll, pitch = attitude_walk(500, 10.0, 3.0, np.random.default_rng(4))
    again, _ = attitude_walk(500, 10.0, 3.0, np.random.default_rng(4))
    np.testing.assert_array_equal(roll, again)
    assert roll[0] == pitch[0] == 0.0
    assert np.abs(np.degrees(np.concatenate([roll, pitch]))).max() <= 10.0 + 1e-9
    assert np.degrees(roll).max() > 7 and np.degrees(roll).min() < -7  # it explores the range


@pytest.mark.parametrize("make, message", [
    (lambda: PinholeCamera.from_fov(8, 64, 60.0), "width must be an integer"),
    (lambda: PinholeCamera.from_fov(64, 64, 0.0), "fov_deg"),
    (lambda: PinholeCamera(64, 64, -10.0, 10.0, 31.5, 31.5), "fx and fy"),
    (lambda: PinholeCamera(64, 64, 50.0, 50.0, 80.0, 31.5), "principal point"),
    (lambda: PinholeCamera(64, 64, 50.0, 50.0, 31.5, math.nan), "finite"),
    (lambda: PinholeCamera.from_fov(64, 64, 90.0, distortion=(-2.0, 0.0, 0.0, 0.0, 0.0)), "folds back"),
    (lambda: render_pinhole(np.zeros((8, 8, 3), np.uint8), TRANSFORM, PinholeCamera.from_fov(32, 32, 60.0),
                            0.0, 0.0, 0.0, 0.0), "altitude"),
    (lambda: render_pinhole(np.zeros((8, 8, 3), np.uint8), TRANSFORM, PinholeCamera.from_fov(32, 32, 60.0),
                            0.0, 0.0, 0.0, 10.0, motion_blur_px=2.5), "motion_blur_px"),
    (lambda: attitude_walk(10, 95.0, 1.0, np.random.default_rng(0)), "attitude walk"),
])
def test_bad_parameters_are_refused(make, message):
    with pytest.raises(ValueError, match=message):
        make()
