# The second reference paper's measurement models and odometry against the first's, on the same
# flights (issue 7, docs/second_paper.md): every measurement × odometry pair flies the same
# trajectories (same seed) over evaluation areas A and B.
#   python -m train.evaluate compare --config python/train/configs/eval/second_paper.yaml --out out/eval/second_paper --publish docs/results/second_paper
name: second_paper
measurements: [embedding, brief, terrain-counts, object-counts]
odometry: [homography, flow]
base:
  seed: 6
  length_km: [1.0, 3.0]
  areas:
    - spec: python/train/configs/areas/val_a.yaml
      trajectories: 10
    - spec: python/train/configs/areas/val_b.yaml
      trajectories: 10
