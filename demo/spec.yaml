# The demo area: 3×3 val tiles (about 1.6 km × 1.6 km), laid out row by row.
name: demo
tiles: [val/1.jpg, val/11.jpg, val/21.jpg, val/22.jpg, val/42.jpg, val/55.jpg, val/64.jpg, val/84.jpg, val/104.jpg]
columns: 3
# Declared georeference (the tiles have none): UTM zone 18N, top-left corner of the mosaic.
crs: EPSG:32618
origin: [583000.0, 4507000.0]
gsd: 0.9
aerial_quality: 85
map_quality: 90
