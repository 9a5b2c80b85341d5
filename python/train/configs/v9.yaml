# Embedding v9 (issue 13): v7 with a map branch whose descriptor turns with the map
# (train.embedding.quarter_turn): f(R x) = D f(x) for a quarter turn R, so the same place turned
# by 90° or 180° is another point of the sphere by construction, not by what the negatives taught.
# base: v7.yaml (96 px, shift negatives, positives within ±10 m, photometric and camera-residual
# augmentation), changed:
#   - model.map.quarter_turns: 4 invariant dimensions, 2 negated by a quarter turn, 10 in five
#     pairs turned by 90° (negated by a half turn);
#   - rotation negatives: one crop per location at +45°; the loss adds every map's three other
#     quarter turns (so the 90°, 135°, 180°, 225°, 270° and 315° negatives cost no rendering);
#   - warm start from every tensor of the v7 export, learning rate 5e-4 with 100 warm-up steps
#     (the map branch's output is a new function of the same weights). The run read v7 from
#     out/v7_models, the files of commit ee62ab0 (models/ before v9):
#       mkdir -p out/v7_models && for f in image.onnx map.onnx model.yaml; do
#         git show ee62ab0:models/$f > out/v7_models/$f; done
base: v7.yaml
model:
  map:
    quarter_turns: {invariant: 4, sign: 2}
data:
  rotation_negatives: 1
  rotation_always: [1]
train:
  steps: 2200
  lr: 5.0e-4
  warmup_steps: 100
  threads: 2
  init_from: out/v7_models
