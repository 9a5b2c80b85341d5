# Embedding v16 (issue 13): v7's networks as shipped (no quarter-turn structure), only the two
# projections retrained on frozen trunks (python -m train.tune_projection), with every map crop's
# own turns by 90°, 180° and 270° described by the trunk and taken as negatives, and the own-turn
# family at weight 1. The A/B beside v15: whether a plain projection can learn the half turn when
# it is shown, or whether it needs v9's structure. Same data, seed and trunks as v15, so the same
# feature bank (runs/v15/feature_bank.pt can be linked into the run directory to skip its 15 min).
base: v15.yaml
model:
  map:
    quarter_turns: null
train:
  steps: 2000
  val_every: 500
