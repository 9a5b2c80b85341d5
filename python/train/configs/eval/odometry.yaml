# The two odometries under the embedding on more flights than second_paper.yaml (issue 7,
# docs/second_paper.md): the same seed, so the first 6 trajectories per area are that comparison's.
#   python -m train.evaluate compare --config python/train/configs/eval/odometry.yaml --out out/eval/odometry --publish docs/results/odometry
name: odometry
measurements: [embedding]
odometry: [homography, flow]
base:
  seed: 6
  length_km: [1.0, 3.0]
  areas:
    - spec: python/train/configs/areas/val_a.yaml
      trajectories: 15
    - spec: python/train/configs/areas/val_b.yaml
      trajectories: 15
