# The second reference paper's measurement models and odometry against the first's, on the same
# flights (issue 7, docs/second_paper.md): every measurement × odometry pair flies the same
# trajectories (same seed) over evaluation areas A and B.
#   python -m train.evaluate compare --config python/train/configs/eval/second_paper.yaml --out out/eval/second_paper --publish docs/results/second_paper
name: second_paper
measurements: [embedding, brief, terrain-counts, object-counts]
odometry: [homography, flow]
# Sharpness K calibrated so that each model's mean weight ratio between the true pose and random
# poses, raised to K, equals the embedding's at K = 1: (64 − 13.5)/(64 − 43) = 2.40 (medians of z
# at true and wrong poses, docs/grid_accuracy.md). Mean weights at 100 true vs 500 random poses on
# the demo area (build/aerloc_bench_terrain --tmap demo/terrain.tmap --poses 100): BRIEF 0.552 vs
# 0.500 → K = ln 2.40 / ln(0.552/0.500) = 8.9; terrain counts 0.695 vs 0.641 → 10.8; object
# counts 0.509 vs 0.376 → 2.9.
measurement_args:
  brief: [--sharpness, 9]
  terrain-counts: [--sharpness, 11]
  object-counts: [--sharpness, 3]
base:
  seed: 6
  length_km: [1.0, 3.0]
  areas:
    - spec: python/train/configs/areas/val_a.yaml
      trajectories: 6
    - spec: python/train/configs/areas/val_b.yaml
      trajectories: 6
