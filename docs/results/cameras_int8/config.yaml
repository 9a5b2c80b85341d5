name: cameras
seed: 6
models: models
node: build/aerloc_node
node_args: []
workers: 2
cache: out/eval/cache
data_root: null
grid_args: {}
terrain_map: false
camera:
  footprint_m: 115.2
  image_px: 128
length_km:
- 1.0
- 2.0
max_steps: 3000
embedding_every: 10
examples: 5
teleport: null
split: val
areas:
- spec: python/train/configs/areas/val_a.yaml
  trajectories: 10
  variants:
    res_96:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 0.0
        tilt_step_deg: 0.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 96
        height: 96
        fov_deg: 60
        altitude_m: 127
    res_128:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 0.0
        tilt_step_deg: 0.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 128
        height: 128
        fov_deg: 60
        altitude_m: 127
    res_640x480:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 0.0
        tilt_step_deg: 0.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 640
        height: 480
        fov_deg: 60
        altitude_m: 250
    res_1280x720:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 0.0
        tilt_step_deg: 0.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 1280
        height: 720
        fov_deg: 60
        altitude_m: 250
    tilt_0:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 0.0
        tilt_step_deg: 0.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 800
        height: 600
        fov_deg: 90
        altitude_m: 300
    tilt_0_no_attitude:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 0.0
        tilt_step_deg: 0.0
        attitude_input: false
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 800
        height: 600
        fov_deg: 90
        altitude_m: 300
    tilt_5_attitude:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 5
        tilt_step_deg: 1.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 800
        height: 600
        fov_deg: 90
        altitude_m: 300
    tilt_5_no_attitude:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 5
        tilt_step_deg: 1.0
        attitude_input: false
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 800
        height: 600
        fov_deg: 90
        altitude_m: 300
    tilt_10_attitude:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 10
        tilt_step_deg: 2.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 800
        height: 600
        fov_deg: 90
        altitude_m: 300
    tilt_10_no_attitude:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 10
        tilt_step_deg: 2.0
        attitude_input: false
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 800
        height: 600
        fov_deg: 90
        altitude_m: 300
    tilt_20_attitude:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 20
        tilt_step_deg: 4.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 800
        height: 600
        fov_deg: 90
        altitude_m: 300
    tilt_20_no_attitude:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 20
        tilt_step_deg: 4.0
        attitude_input: false
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 800
        height: 600
        fov_deg: 90
        altitude_m: 300
    lens_k1_0.05:
      trajectories: 10
      camera:
        model: pinhole
        k1: -0.05
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 0.0
        tilt_step_deg: 0.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 1280
        height: 720
        fov_deg: 60
        altitude_m: 250
    lens_barrel_tilt_10:
      trajectories: 10
      camera:
        model: pinhole
        k1: -0.12
        k2: 0.02
        p1: 0.001
        p2: -0.0008
        k3: 0.0
        tilt_walk_deg: 10
        tilt_step_deg: 2.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 800
        height: 600
        fov_deg: 90
        altitude_m: 300
    lens_barrel_tilt_10_no_attitude:
      trajectories: 10
      camera:
        model: pinhole
        k1: -0.12
        k2: 0.02
        p1: 0.001
        p2: -0.0008
        k3: 0.0
        tilt_walk_deg: 10
        tilt_step_deg: 2.0
        attitude_input: false
        attitude_noise_deg: 0.0
        motion_blur_px: 0
        width: 800
        height: 600
        fov_deg: 90
        altitude_m: 300
    blur_4px:
      trajectories: 10
      camera:
        model: pinhole
        k1: 0.0
        k2: 0.0
        p1: 0.0
        p2: 0.0
        k3: 0.0
        tilt_walk_deg: 0.0
        tilt_step_deg: 0.0
        attitude_input: true
        attitude_noise_deg: 0.0
        motion_blur_px: 4
        width: 640
        height: 480
        fov_deg: 60
        altitude_m: 250
  name: val_a
