name: demo
crs: EPSG:32618
geotransform:
- 583000.0
- 0.9
- 0.0
- 4507000.0
- 0.0
- -0.9
aerial: aerial.jpg
map: map.jpg
source:
  tiles:
  - val/1.jpg
  - val/11.jpg
  - val/21.jpg
  - val/22.jpg
  - val/42.jpg
  - val/55.jpg
  - val/64.jpg
  - val/84.jpg
  - val/104.jpg
  columns: 3
