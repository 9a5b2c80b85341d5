name: second_paper
measurements:
- embedding
- brief
- terrain-counts
- object-counts
odometry:
- homography
- flow
measurement_args:
  brief:
  - --sharpness
  - 9
  terrain-counts:
  - --sharpness
  - 11
  object-counts:
  - --sharpness
  - 3
base:
  seed: 6
  length_km:
  - 1.0
  - 3.0
  areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 6
  - spec: python/train/configs/areas/val_b.yaml
    trajectories: 6
