# Embedding v11 (issue 13): v9 trained on with the own-turn family (loss.turn_weight): each
# image against its own place's map and that map turned by 90°, 180° and 270°. v9 kept enough of
# each descriptor in the 6 dimensions a half turn leaves alone that the half-turned map was still
# retrieved for 19.1% of the val images, while those turned maps were 3 of about 4N negatives per
# anchor; v10 (every dimension paired) started far behind and was stopped (models/README.md).
# Warm start from every tensor of the v9 export in out/v9_models (training in runs/v9, exported
# with `python -m train.export --run ../runs/v9 --out ../out/v9_models`), learning rate 3e-4,
# 1000 steps.
base: v9.yaml
loss:
  turn_weight: 2.0
train:
  steps: 1000
  lr: 3.0e-4
  warmup_steps: 50
  init_from: out/v9_models
