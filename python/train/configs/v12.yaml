# Embedding v12 (issue 13): v11 trained on for 1500 more steps with the same own-turn weight.
# v11's 500-pair val top-1% was still rising when its cosine schedule ended (85.8% at step 250,
# 87.2% at 1000; models/README.md, "v11"): does more training give back the 0° recall that the
# own-turn family cost, while the half turn stays down? Warm start from v11's checkpoint
# (runs/v11, `python -m train.train --config train/configs/v11.yaml --out ../runs/v11`).
base: v11.yaml
train:
  steps: 1500
  lr: 2.0e-4
  warmup_steps: 50
  init_from: runs/v11
