# Real cameras (issue 19, item 6): frames as a real camera records them, rendered by a camera of
# their own (train.sim.pinhole: pinhole, OpenCV distortion, roll/pitch random walks, motion blur),
# flown through the node with --camera (its calibration, written per flight) and, where
# attitude_input is true, attitude_t messages with the true roll, pitch and height (the node then
# derives the scale from the height: image_t's metres_per_pixel is 0). The control is the base
# imagery with the ideal camera (the config's camera: nadir, 128 px, the training crops' renderer);
# every variant flies the same 10 trajectories (same seeds) with its own camera.
#   python -m train.evaluate flights --config python/train/configs/eval/cameras.yaml --out out/eval/cameras
#
# Heights: the node's working frame (128 px at 0.9 m/px, 115.2 m) must lie inside the raw frame at
# the flight's lowest altitude factor (0.8) and at the tilt (else the frame is predicted only and
# counted in status_t.images_unrectifiable). Nadir ground resolution at factor 1 (altitude / f; the
# flight's factor 0.8–1.25 scales it):
#   96 px, 60°, 127 m: 1.53 m/px  |  128 px, 60°, 127 m: 1.15 m/px  (the smallest frames that hold
#   the working footprint at factor 0.8: coarser than the control's 0.9 m/px, by construction)
#   640 × 480, 60°, 250 m: 0.45 m/px  |  1280 × 720, 60°, 250 m: 0.23 m/px
#   800 × 600, 90°, 300 m: 0.75 m/px (the tilt camera: at ±20° the footprint stays inside; roll and
#   pitch each within ±20° put the optical axis beyond the node's 25° limit on ~2.5% of frames)
# A 1280 × 720 flight's log is ~0.8 GB (RGB frames), written under OUT and removed after the flight.
name: cameras
seed: 6
length_km: [1.0, 2.0]
camera: {footprint_m: 115.2, image_px: 128}   # the control: ideal, nadir, 0.9 m/px
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 10
    variants:
      # Resolution (nadir, no distortion)
      res_96: {trajectories: 10, camera: {model: pinhole, width: 96, height: 96, fov_deg: 60, altitude_m: 127}}
      res_128: {trajectories: 10, camera: {model: pinhole, width: 128, height: 128, fov_deg: 60, altitude_m: 127}}
      res_640x480: {trajectories: 10, camera: {model: pinhole, width: 640, height: 480, fov_deg: 60, altitude_m: 250}}
      res_1280x720: {trajectories: 10, camera: {model: pinhole, width: 1280, height: 720, fov_deg: 60, altitude_m: 250}}
      # Tilt: roll and pitch random walks within ±5/±10/±20° (steps of a fifth of the bound per frame),
      # with the true attitude given to the node and without (image_t then states the nadir scale, and
      # the node estimates roll and pitch from the frames: --visual-attitude, on by default);
      # tilt_0 is their level reference with the same camera, and tilt_0_no_attitude checks that the
      # estimate costs a level camera nothing.
      tilt_0: {trajectories: 10, camera: {model: pinhole, width: 800, height: 600, fov_deg: 90, altitude_m: 300}}
      tilt_0_no_attitude: {trajectories: 10, camera: {model: pinhole, width: 800, height: 600, fov_deg: 90, altitude_m: 300, attitude_input: false}}
      tilt_5_attitude: {trajectories: 10, camera: {model: pinhole, width: 800, height: 600, fov_deg: 90, altitude_m: 300, tilt_walk_deg: 5}}
      tilt_5_no_attitude: {trajectories: 10, camera: {model: pinhole, width: 800, height: 600, fov_deg: 90, altitude_m: 300, tilt_walk_deg: 5, attitude_input: false}}
      tilt_10_attitude: {trajectories: 10, camera: {model: pinhole, width: 800, height: 600, fov_deg: 90, altitude_m: 300, tilt_walk_deg: 10}}
      tilt_10_no_attitude: {trajectories: 10, camera: {model: pinhole, width: 800, height: 600, fov_deg: 90, altitude_m: 300, tilt_walk_deg: 10, attitude_input: false}}
      tilt_20_attitude: {trajectories: 10, camera: {model: pinhole, width: 800, height: 600, fov_deg: 90, altitude_m: 300, tilt_walk_deg: 20}}
      tilt_20_no_attitude: {trajectories: 10, camera: {model: pinhole, width: 800, height: 600, fov_deg: 90, altitude_m: 300, tilt_walk_deg: 20, attitude_input: false}}
      # Radial distortion: the issue's k1 = −0.05 on the 1280 × 720 camera, and a stronger barrel lens
      # with decentring (the node's integration test's) on the tilt camera at ±10° with attitude.
      lens_k1_0.05: {trajectories: 10, camera: {model: pinhole, width: 1280, height: 720, fov_deg: 60, altitude_m: 250, k1: -0.05}}
      lens_barrel_tilt_10: {trajectories: 10, camera: {model: pinhole, width: 800, height: 600, fov_deg: 90, altitude_m: 300, k1: -0.12, k2: 0.02, p1: 0.001, p2: -0.0008, tilt_walk_deg: 10}}
      # The same lens without attitude input: the attitude from the frames through the distortion.
      lens_barrel_tilt_10_no_attitude: {trajectories: 10, camera: {model: pinhole, width: 800, height: 600, fov_deg: 90, altitude_m: 300, k1: -0.12, k2: 0.02, p1: 0.001, p2: -0.0008, tilt_walk_deg: 10, attitude_input: false}}
      # Motion blur: a 4-px box along the flight direction (1.8 m at 0.45 m/px).
      blur_4px: {trajectories: 10, camera: {model: pinhole, width: 640, height: 480, fov_deg: 60, altitude_m: 250, motion_blur_px: 4}}
