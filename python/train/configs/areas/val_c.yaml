# Evaluation area C (issue 6): 10 × 9 val tiles, 5400 m × 4860 m = 26.2 km² at 0.9 m/px.
# Tiles: positions 180–269 of a seeded shuffle of val/1…700.jpg without the demo's tiles
# (train.sim.area.pick_tiles, arguments under `selection`); areas A, B, C take disjoint positions of
# the same shuffle, so they share no tile with each other or with demo/. Never training tiles.
# The tiles are unrelated places: the seams between them are abrupt.
name: val_c
selection: {split: val, available: 700, seed: 6, exclude: demo/spec.yaml, start: 180, count: 90}
columns: 10
# Declared georeference (the tiles have none): UTM zone 18N, top-left corner of the mosaic.
crs: EPSG:32618
origin: [610000.0, 4515000.0]
gsd: 0.9
aerial_quality: 85
map_quality: 90
tiles: [val/639.jpg, val/173.jpg, val/351.jpg, val/138.jpg, val/176.jpg, val/103.jpg, val/424.jpg, val/596.jpg, val/588.jpg, val/349.jpg, val/625.jpg, val/46.jpg, val/78.jpg, val/608.jpg, val/684.jpg, val/9.jpg, val/642.jpg, val/87.jpg, val/127.jpg, val/28.jpg, val/86.jpg, val/334.jpg, val/478.jpg, val/495.jpg, val/313.jpg, val/344.jpg, val/447.jpg, val/200.jpg, val/563.jpg, val/99.jpg, val/85.jpg, val/499.jpg, val/500.jpg, val/516.jpg, val/222.jpg, val/686.jpg, val/374.jpg, val/402.jpg, val/30.jpg, val/97.jpg, val/275.jpg, val/458.jpg, val/284.jpg, val/218.jpg, val/112.jpg, val/549.jpg, val/115.jpg, val/467.jpg, val/324.jpg, val/553.jpg, val/697.jpg, val/354.jpg, val/355.jpg, val/693.jpg, val/472.jpg, val/212.jpg, val/323.jpg, val/587.jpg, val/700.jpg, val/474.jpg, val/594.jpg, val/695.jpg, val/425.jpg, val/418.jpg, val/74.jpg, val/559.jpg, val/34.jpg, val/672.jpg, val/660.jpg, val/255.jpg, val/39.jpg, val/532.jpg, val/404.jpg, val/10.jpg, val/603.jpg, val/483.jpg, val/514.jpg, val/201.jpg, val/429.jpg, val/93.jpg, val/347.jpg, val/403.jpg, val/314.jpg, val/129.jpg, val/357.jpg, val/146.jpg, val/416.jpg, val/158.jpg, val/224.jpg, val/396.jpg]
