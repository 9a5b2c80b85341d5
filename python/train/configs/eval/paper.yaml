# The paper's experiment (paper 1, §V.C–VI) on three patchwork areas of val tiles (issue 6):
#   python -m train.evaluate flights --config python/train/configs/eval/paper.yaml --out out/eval/paper
# 100 trajectories per area, 1–7 km (≈ 4 km on average); area A also flown under six appearance
# variants (the same first 20 trajectories, as the paper flew Bristol with three years' imagery).
name: paper
seed: 6                      # trajectory seeds derive from (seed, area name, index)
models: models               # copied into OUT/models at the first run
node: build/aerloc_node
node_args: []                # the node's defaults (DEVELOPERS.md: where they depart from the paper's filter)
workers: 2
cache: out/eval/cache        # built areas and grids (python -m train.grid, its defaults), git-ignored
camera: {footprint_m: 115.2, image_px: 128}   # the model's footprint; 0.9 m/px frames
length_km: [1.0, 7.0]        # trajectory length ~ U(1, 7) km
max_steps: 3000
embedding_every: 10          # embedding diagnostic on every 10th frame
examples: 5                  # trajectories drawn per area in fig5_AREA.png
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 100
    variants: {colour: 20, bright: 20, contrast: 20, haze: 20, blur: 20, jpeg: 20}
  - spec: python/train/configs/areas/val_b.yaml
    trajectories: 100
  - spec: python/train/configs/areas/val_c.yaml
    trajectories: 100
