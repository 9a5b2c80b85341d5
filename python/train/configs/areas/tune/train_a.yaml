# Tuning area (node defaults are chosen on train tiles and checked on the val areas A, B, C):
# 10 × 9 train tiles, 5400 m × 4860 m = 26.2 km² at 0.9 m/px, laid out as val_a.yaml. Tiles:
# positions 0–89 of a seeded shuffle of train/1…1096.jpg (train.sim.area.pick_tiles, arguments under
# `selection`). The embedding was trained on these tiles' crops, so this area measures how a node
# setting trades one behaviour against another, not how well aerloc localises: that is what the
# val areas are for. Flown by eval/tune_flights.yaml and eval/tune_kidnapped.yaml.
name: train_a
selection: {split: train, available: 1096, seed: 6, exclude: [], start: 0, count: 90}
columns: 10
# Declared georeference (the tiles have none): UTM zone 18N, top-left corner of the mosaic.
crs: EPSG:32618
origin: [600000.0, 4525000.0]
gsd: 0.9
aerial_quality: 85
map_quality: 90
tiles: [train/168.jpg, train/871.jpg, train/47.jpg, train/618.jpg, train/403.jpg, train/336.jpg, train/799.jpg, train/526.jpg, train/825.jpg, train/455.jpg, train/103.jpg, train/171.jpg, train/108.jpg, train/713.jpg, train/1007.jpg, train/898.jpg, train/91.jpg, train/96.jpg, train/391.jpg, train/917.jpg, train/607.jpg, train/1057.jpg, train/76.jpg, train/709.jpg, train/680.jpg, train/162.jpg, train/116.jpg, train/760.jpg, train/490.jpg, train/5.jpg, train/643.jpg, train/496.jpg, train/105.jpg, train/440.jpg, train/118.jpg, train/219.jpg, train/184.jpg, train/27.jpg, train/217.jpg, train/994.jpg, train/234.jpg, train/186.jpg, train/415.jpg, train/1074.jpg, train/446.jpg, train/522.jpg, train/195.jpg, train/77.jpg, train/845.jpg, train/654.jpg, train/748.jpg, train/107.jpg, train/955.jpg, train/904.jpg, train/62.jpg, train/1083.jpg, train/266.jpg, train/1010.jpg, train/154.jpg, train/900.jpg, train/207.jpg, train/875.jpg, train/569.jpg, train/676.jpg, train/257.jpg, train/331.jpg, train/687.jpg, train/243.jpg, train/290.jpg, train/319.jpg, train/245.jpg, train/95.jpg, train/487.jpg, train/678.jpg, train/506.jpg, train/509.jpg, train/810.jpg, train/84.jpg, train/1020.jpg, train/328.jpg, train/723.jpg, train/790.jpg, train/305.jpg, train/908.jpg, train/167.jpg, train/544.jpg, train/859.jpg, train/891.jpg, train/289.jpg, train/919.jpg]
