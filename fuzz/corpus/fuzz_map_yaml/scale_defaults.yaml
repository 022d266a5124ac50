image: map.pgm
resolution: 0.05
origin: [1, 2, 3]
mode: scale
