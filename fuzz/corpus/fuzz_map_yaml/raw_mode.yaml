image: 'map.pgm'
resolution: 1e-1
origin: [0, 0, -3.14]
mode: raw
free_thresh: 0.5
occupied_thresh: 0.5
