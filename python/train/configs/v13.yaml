# Embedding v13 (issue 13): v11 with a quarter of its own-turn weight (loss.turn_weight 0.5
# against 2.0), the same start (every tensor of the v9 export in out/v9_models) and the same
# 1000 steps: a second point of the trade-off between the half turn and the 0° recall
# (models/README.md, "v10 to v13").
base: v11.yaml
loss:
  turn_weight: 0.5
