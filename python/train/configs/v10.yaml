# Embedding v10 (issue 13): v9 with every dimension in pairs, so that a half turn negates the
# map descriptor (the antipode, distance 2 × 32) and a quarter turn moves it by 32√2, for every
# crop. v9 kept 4 invariant and 2 sign dimensions for orientation-free content; the network put
# enough of each descriptor there that the half-turned map was still retrieved for 19.1% of the
# val images (models/README.md, "v9"). The same start as v9 (every tensor of the v7 export in
# out/v7_models, the files of commit ee62ab0), the same 2200 steps:
#   mkdir -p out/v7_models && for f in image.onnx map.onnx model.yaml; do
#     git show ee62ab0:models/$f > out/v7_models/$f; done
base: v9.yaml
model:
  map:
    quarter_turns: {invariant: 0, sign: 0}
