# Embedding v17 (issue 13): v15 with each trunk's last residual block trained too
# (projection_tuning.trainable_blocks 1): the projections alone on v7's frozen trunks reached the
# half turn (5.9%) but lost 7 points of 0° recall (86.3%), the trunks unable to follow; the last
# block (256 channels at 6 × 6, a fifth of a pass's FLOPs) is the cheapest part that can.
base: v15.yaml
projection_tuning:
  bank_batches: 200
  trainable_blocks: 1
train:
  steps: 1200
  lr: 5.0e-4
  warmup_steps: 50
  val_every: 400
  checkpoint_every: 200
