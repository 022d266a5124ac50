"""A square loop map written to a folder: an 8 m square with corridors 2.6 m wide, its centerline
driven counter-clockwise from the bottom straight, so its four straights head 0, 90, 180 and 270
degrees (the along-track slice and the intervention pictures are checked on it)."""

from __future__ import annotations

import numpy as np
from PIL import Image

RES = 0.05
ORIGIN = (-1.0, 2.0)
SIDE, CORRIDOR = 8.0, 2.6  # the loop: an 8 m square, corridors 2.6 m wide (a coarse kernel is not empty)


def write_square_loop(folder, name="loop"):
    """A square loop map (yaml, png, centerline csv driven counter-clockwise from the bottom straight)."""
    n = round(SIDE / RES)
    jj, ii = np.mgrid[0:n, 0:n]
    x, y = (ii + 0.5) * RES, (jj + 0.5) * RES
    free = ~((x > CORRIDOR) & (x < SIDE - CORRIDOR) & (y > CORRIDOR) & (y < SIDE - CORRIDOR))
    free[:2, :] = free[-2:, :] = free[:, :2] = free[:, -2:] = False
    Image.fromarray(np.where(free[::-1], 255, 0).astype(np.uint8)).save(folder / f"{name}.png")
    (folder / f"{name}.yaml").write_text(
        f"image: {name}.png\nresolution: {RES}\norigin: [{ORIGIN[0]}, {ORIGIN[1]}, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    mid, far = CORRIDOR / 2, SIDE - CORRIDOR / 2
    corners = [(mid, mid), (far, mid), (far, far), (mid, far), (mid, mid)]
    rows = []
    for (x0, y0), (x1, y1) in zip(corners, corners[1:]):
        for t in np.arange(0.0, 1.0, 0.25 / (far - mid)):
            rows.append((ORIGIN[0] + x0 + t * (x1 - x0), ORIGIN[1] + y0 + t * (y1 - y0)))
    half = CORRIDOR / 2 - 0.1  # the frame's two pixels
    (folder / f"{name}_centerline.csv").write_text(
        "".join(f"{px:.4f},{py:.4f},{half},{half}\n" for px, py in rows))
    return folder / f"{name}.yaml"
