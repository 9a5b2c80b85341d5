# Embedding v5 (issue 13): v3's recipe from scratch, with the half turn always a negative, for a
# run of hours rather than v3's 85 min.
# v4 (v3 trained on for 65 min with the half turn always a negative) left the half-turned map at
# v3's distance from its image; models/README names a longer run from scratch with those
# negatives as the next step. From v4.yaml (rotation negatives 3 with rotation_always [4],
# photometric augmentation of the aerial branch, eq. 1 as written, distinct tiles, flatten
# pooling on both branches), changed:
#   - no warm start: flatten pooling and the half-turn negatives from step 0;
#   - 6000 steps at v3's learning rate (1e-3, cosine, 200 warm-up steps): ~5 h at ~3 s per step
#     (fp32, 2 threads on the 2-core EPYC), so the run spans sessions: rerunning the command
#     resumes from runs/v5's last checkpoint (train.training.trainer), `--until-step S` stops at S.
#   python -m train.train --config train/configs/v5.yaml --out ../runs/v5 [--until-step S]
base: v3.yaml
data:
  rotation_negatives: 3
  rotation_always: [4]
train:
  steps: 6000
  warmup_steps: 200
  threads: 2
  init_from: null
