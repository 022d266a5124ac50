# map_server yaml, block origin, quoted image
---
image: "map.pgm"  # the PGM beside it
mode: trinary
resolution: 0.025
origin:
  - -1.5
  - 2.0   # y
  - 0.1
negate: 1
occupied_thresh: 0.7
free_thresh: 0.2
unknown_key: ignored
