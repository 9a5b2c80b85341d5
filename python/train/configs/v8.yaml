# Embedding v8 (issue 13; not shipped: within the noise of v7 on every val figure, models/README.md): v7 trained on with v7's recipe, for its two open targets (the half
# turn ≤ 3%, the true 45° bin nearest ≥ 95%). v7's 500-pair val curve and its half-turn
# recall were still improving when its 6000 steps ended (models/README.md, Limitations).
# base: v7.yaml, changed:
#   - warm start from every tensor of the v7 export, as models/ held it at commit aa0a821:
#       mkdir -p out/v7_models && for f in image.onnx map.onnx model.yaml; do
#         git show aa0a821:models/$f > out/v7_models/$f; done
base: v7.yaml
train:
  init_from: out/v7_models
