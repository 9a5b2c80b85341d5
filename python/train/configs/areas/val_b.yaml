# Evaluation area B (issue 6): 10 × 9 val tiles, 5400 m × 4860 m = 26.2 km² at 0.9 m/px.
# Tiles: positions 90–179 of a seeded shuffle of val/1…700.jpg without the demo's tiles
# (train.sim.area.pick_tiles, arguments under `selection`); areas A, B, C take disjoint positions of
# the same shuffle, so they share no tile with each other or with demo/. Never training tiles.
# The tiles are unrelated places: the seams between them are abrupt.
name: val_b
selection: {split: val, available: 700, seed: 6, exclude: demo/spec.yaml, start: 90, count: 90}
columns: 10
# Declared georeference (the tiles have none): UTM zone 18N, top-left corner of the mosaic.
crs: EPSG:32618
origin: [600000.0, 4515000.0]
gsd: 0.9
aerial_quality: 85
map_quality: 90
tiles: [val/264.jpg, val/607.jpg, val/274.jpg, val/573.jpg, val/82.jpg, val/271.jpg, val/130.jpg, val/123.jpg, val/612.jpg, val/484.jpg, val/541.jpg, val/562.jpg, val/443.jpg, val/690.jpg, val/605.jpg, val/471.jpg, val/371.jpg, val/681.jpg, val/659.jpg, val/308.jpg, val/592.jpg, val/373.jpg, val/669.jpg, val/431.jpg, val/657.jpg, val/105.jpg, val/211.jpg, val/406.jpg, val/462.jpg, val/8.jpg, val/524.jpg, val/475.jpg, val/656.jpg, val/567.jpg, val/177.jpg, val/128.jpg, val/228.jpg, val/263.jpg, val/426.jpg, val/3.jpg, val/306.jpg, val/523.jpg, val/434.jpg, val/679.jpg, val/489.jpg, val/624.jpg, val/622.jpg, val/154.jpg, val/359.jpg, val/423.jpg, val/552.jpg, val/668.jpg, val/438.jpg, val/168.jpg, val/394.jpg, val/561.jpg, val/507.jpg, val/370.jpg, val/480.jpg, val/539.jpg, val/465.jpg, val/504.jpg, val/414.jpg, val/522.jpg, val/476.jpg, val/667.jpg, val/430.jpg, val/584.jpg, val/15.jpg, val/94.jpg, val/641.jpg, val/412.jpg, val/181.jpg, val/614.jpg, val/48.jpg, val/665.jpg, val/621.jpg, val/125.jpg, val/698.jpg, val/197.jpg, val/333.jpg, val/635.jpg, val/122.jpg, val/512.jpg, val/350.jpg, val/329.jpg, val/67.jpg, val/69.jpg, val/432.jpg, val/589.jpg]
