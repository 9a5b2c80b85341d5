# The converged flag under appearance change (issue 15 item 2): area A's first trajectories under
# the base imagery and the six full-strength appearance variants of paper.yaml (same seeds), for
# the share of flagged steps that are ≥ 95 m off (summary.md, "Confidence").
#   python -m train.evaluate flights --config python/train/configs/eval/flag_variants.yaml \
#       --out out/eval/flag_variants --workers 1
name: flag_variants
seed: 6
embedding_every: 0           # no embedding diagnostic: this config is about the filter's flag
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 4
    variants: {colour: 4, bright: 4, contrast: 4, haze: 4, blur: 4, jpeg: 4}
