"""Naive reference for the viability kernel: the greatest fixed point by whole-array numpy operations
over the successor table and K⁰ that the C++ build exports. Obviously correct and slow — small maps
only. The C++ build must equal it bit for bit.

    K⁰ = drivable states (repeated over the actuator bins: steering × speed)
    K^{i+1}[x] = K^i[x] and, for every sub-cell u of x, some mode m usable from x's actuator bin has
                 every endpoint successor of (x, u, m) in K^i and every footprint check of (x, u, m)
                 in the footprint set F (a mode with no items passes: a stopped car braking)
    off the grid is unsafe
"""

from __future__ import annotations

import numpy as np


def and_shifted(ok: np.ndarray, a: np.ndarray, di: int, dj: int) -> None:
    """ok &= shifted(a, di, dj), in place."""
    nx, ny = a.shape
    i0, i1 = max(0, -di), min(nx, nx - di)
    j0, j1 = max(0, -dj), min(ny, ny - dj)
    if i0 >= i1 or j0 >= j1:
        ok[:] = False
        return
    ok[:i0] = False
    ok[i1:] = False
    ok[:, :j0] = False
    ok[:, j1:] = False
    ok[i0:i1, j0:j1] &= a[i0 + di : i1 + di, j0 + dj : j1 + dj]


def reference_kernel(drivable: np.ndarray, footprint: np.ndarray, table: dict, max_sweeps: int = 100000) -> tuple:
    """(safe [nx, ny, headings, actuator bins] bool, sweeps) from K⁰ [nx, ny, headings], the footprint
    set F [nx, ny, check_headings] and the table dict of ViabilityKernel.successor_table() (its
    "steer_bins" are the actuator bins)."""
    H, S, U, M = table["headings"], table["steer_bins"], table["sub_cells"], table["modes"]
    usable = table["usable"].astype(bool).reshape(S, M)
    es, ends = table["endpoint_start"], table["endpoints"].astype(int)
    cs, checks = table["check_start"], table["checks"].astype(int)
    # Stored [h, s, i, j] so that each (h, s) slice is one contiguous 2-D array.
    k0 = np.ascontiguousarray(np.moveaxis(drivable.astype(bool), 2, 0))
    f0 = np.ascontiguousarray(np.moveaxis(footprint.astype(bool), 2, 0))
    assert k0.shape[0] == H and f0.shape[0] == table["check_headings"]
    kernel = np.repeat(k0[:, None], S, axis=1)
    for sweep in range(1, max_sweeps + 1):
        new = kernel.copy()
        for h in range(H):
            for s in range(S):
                keep = kernel[h, s].copy()
                for u in range(U):
                    if not keep.any():
                        break
                    some_mode = np.zeros_like(keep)
                    for m in range(M):
                        if not usable[s, m]:
                            continue
                        e = ((h * S + s) * U + u) * M + m
                        ok = keep.copy()  # only states still in K^i matter
                        for di, dj, h2, s2 in ends[es[e] : es[e + 1]]:
                            and_shifted(ok, kernel[h2, s2], di, dj)
                        for di, dj, h2 in checks[cs[e] : cs[e + 1]]:
                            and_shifted(ok, f0[h2], di, dj)
                        some_mode |= ok
                    keep &= some_mode
                new[h, s] = keep
        if np.array_equal(new, kernel):
            return np.ascontiguousarray(np.moveaxis(kernel, (0, 1), (2, 3))), sweep
        kernel = new
    raise RuntimeError("reference kernel did not converge")


def kernel_array(kernel) -> np.ndarray:
    """The C++ kernel as [nx, ny, headings, actuator bins] bool (bin = speed bin · steer bins + steer bin)."""
    ns = kernel.steer_bins
    bins = [kernel.safe_array(steer_bin=a % ns, speed_bin=a // ns) for a in range(kernel.actuator_bins)]
    return np.stack(bins, axis=3)
