name: odometry
measurements:
- embedding
odometry:
- homography
- flow
base:
  seed: 6
  length_km:
  - 1.0
  - 3.0
  areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 15
  - spec: python/train/configs/areas/val_b.yaml
    trajectories: 15
measurement_args: {}
