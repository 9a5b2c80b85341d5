# Embedding v15 (issue 13): v7's trunks kept as shipped, only the two projections retrained
# (python -m train.tune_projection, train.embedding.projection_tuning) with v9's map branch that
# turns with its crop and v11's own-turn family. A full v9 + v11 run is 10 s per step on this
# session's 2-core CPU (4-6 hours); a step on banked trunk features costs milliseconds.
base: v9.yaml
loss:
  turn_weight: 1.0
projection_tuning:
  bank_batches: 300
train:
  steps: 4000
  lr: 1.0e-3
  warmup_steps: 100
  val_every: 1000
  checkpoint_every: 500
  init_from: models
