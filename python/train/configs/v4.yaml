# Embedding v4 (issue 13): the shipped v3 trained on, with the half turn always among the
# rotation negatives.
# base: v3.yaml (rotation negatives, photometric augmentation of the aerial branch, eq. 1 as
# written, distinct tiles, flatten pooling), changed:
#   - rotation_negatives 3 with rotation_always [4]: every location's map turned by 180° is a
#     negative, beside two other offsets drawn from the remaining six. v3 (two offsets drawn
#     uniformly) still retrieved the half-turned map for 36.6% of val images, against ≤ 14.4%
#     for every other offset;
#   - warm start from the shipped export (train.init_from: models, train.embedding.from_export:
#     v3's run directory does not ship), learning rate 1.5e-4 (v3: 1e-3; 5e-4 dropped the
#     500-pair val top-1% from v3's 79.8% to 63.8% by step 250), 1300 steps: what the session's
#     time allowed at ~3.3 s per step (fp32 on the 2-core EPYC, 2 threads);
#   - 2 threads.
base: v3.yaml
data:
  rotation_negatives: 3
  rotation_always: [4]
train:
  steps: 1300
  lr: 1.5e-4
  warmup_steps: 50
  threads: 2
  init_from: models
