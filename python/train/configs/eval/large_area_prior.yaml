# Initialisation from a prior (issue 18 items 1 and 5): large_area.yaml's flights over the 151.6 km²
# val_large area (the same seeds and lengths), the node started with --prior LAT,LON,R: a disc of
# radius R whose centre is drawn so that the flight's start is uniform over it, with no heading, and
# for prior_1km_heading a heading off the true one by N(0, 10°) (an autopilot's compass at GNSS
# loss; worker.prior_argument). The base imagery row is the global, retrieval-seeded start of the same run.
#   python -m train.evaluate flights --config python/train/configs/eval/large_area_prior.yaml --out out/eval/large_prior
# The issue's target: with a 1 km radius, locked within 30 steps in ≥ 95% of flights
# (python -m train.evaluate lock-curves, docs/results/large_area).
name: large_area_prior
seed: 18
models: models
node: build/aerloc_node
node_args: []
workers: 2
cache: out/eval/cache
camera: {footprint_m: 115.2, image_px: 128}
length_km: [3.0, 4.0]
max_steps: 3000
embedding_every: 0
examples: 5
areas:
  - spec: python/train/configs/areas/large/val_large.yaml
    trajectories: 20
    variants:
      prior_250m: {trajectories: 20, prior_radius_m: 250}
      prior_1km: {trajectories: 20, prior_radius_m: 1000}
      prior_1km_heading: {trajectories: 20, prior_radius_m: 1000, prior_yaw_sigma_deg: 10}
      prior_5km: {trajectories: 20, prior_radius_m: 5000}
      # The autopilot's heading at every frame (aerloc.heading_t, σ 10°: a per-flight bias and
      # per-frame noise, each N(0, 7.1°); docs/heading.md), from a 1 km prior and from nothing.
      prior_1km_compass: {trajectories: 20, prior_radius_m: 1000, heading_sigma_deg: 10}
      compass: {trajectories: 20, heading_sigma_deg: 10}
