# CPU configuration: the best model this project's 2-core AVX2 development machine trains in
# about two hours. It is the walking-skeleton recipe (skeleton.yaml: two ~1.2 M-parameter
# ResNets, 64 px over 115.2 m, 32 locations × K = 2 views, Adam 1e-3, warm-up + cosine) run
# twice as long: the shipped 4000-step skeleton took 60.5 min of wall time (0.91 s per step
# including validation, 81 pairs/s fp32 in the steps) and was still underfitting (train 73% vs
# val 70% top-1% recall, val recall still rising when the learning rate had decayed), so the
# extra hour goes into steps, not width. 8000 steps ≈ 2 h 1 min on that machine when idle;
# `python -m train.bench_throughput --configs cpu` measures a step on another one.
# Not trained yet (models/README.md).
base: skeleton.yaml
train:
  steps: 8000
  threads: 2
