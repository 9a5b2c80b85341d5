# Evaluation area A (issue 6): 10 × 9 val tiles, 5400 m × 4860 m = 26.2 km² at 0.9 m/px.
# Tiles: positions 0–89 of a seeded shuffle of val/1…700.jpg without the demo's tiles
# (train.sim.area.pick_tiles, arguments under `selection`); areas A, B, C take disjoint positions of
# the same shuffle, so they share no tile with each other or with demo/. Never training tiles.
# The tiles are unrelated places: the seams between them are abrupt.
name: val_a
selection: {split: val, available: 700, seed: 6, exclude: demo/spec.yaml, start: 0, count: 90}
columns: 10
# Declared georeference (the tiles have none): UTM zone 18N, top-left corner of the mosaic.
crs: EPSG:32618
origin: [590000.0, 4515000.0]
gsd: 0.9
aerial_quality: 85
map_quality: 90
tiles: [val/81.jpg, val/421.jpg, val/160.jpg, val/91.jpg, val/388.jpg, val/54.jpg, val/337.jpg, val/540.jpg, val/442.jpg, val/611.jpg, val/515.jpg, val/90.jpg, val/413.jpg, val/145.jpg, val/287.jpg, val/644.jpg, val/77.jpg, val/13.jpg, val/6.jpg, val/531.jpg, val/558.jpg, val/266.jpg, val/570.jpg, val/192.jpg, val/220.jpg, val/252.jpg, val/296.jpg, val/490.jpg, val/542.jpg, val/691.jpg, val/58.jpg, val/92.jpg, val/62.jpg, val/604.jpg, val/363.jpg, val/328.jpg, val/207.jpg, val/378.jpg, val/468.jpg, val/291.jpg, val/52.jpg, val/511.jpg, val/302.jpg, val/464.jpg, val/114.jpg, val/615.jpg, val/400.jpg, val/479.jpg, val/661.jpg, val/510.jpg, val/124.jpg, val/134.jpg, val/171.jpg, val/226.jpg, val/647.jpg, val/265.jpg, val/452.jpg, val/352.jpg, val/520.jpg, val/163.jpg, val/379.jpg, val/288.jpg, val/175.jpg, val/685.jpg, val/626.jpg, val/182.jpg, val/569.jpg, val/398.jpg, val/151.jpg, val/365.jpg, val/456.jpg, val/83.jpg, val/317.jpg, val/88.jpg, val/595.jpg, val/63.jpg, val/410.jpg, val/623.jpg, val/460.jpg, val/240.jpg, val/579.jpg, val/646.jpg, val/272.jpg, val/253.jpg, val/699.jpg, val/126.jpg, val/387.jpg, val/185.jpg, val/148.jpg, val/422.jpg]
