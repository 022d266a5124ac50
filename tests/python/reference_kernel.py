"""Naive reference for the viability kernel: the greatest fixed point by whole-array numpy operations
over the successor table and K⁰ that the C++ build exports. Obviously correct and slow — small maps
only. The C++ build must equal it bit for bit.

    K⁰ = drivable states (repeated over steering bins)
    K^{i+1}[x] = K^i[x] and, for every sub-cell u of x, some mode m has every endpoint successor
                 of (x, u, m) in K^i and every footprint check of (x, u, m) in K⁰
    off the grid is unsafe
"""

from __future__ import annotations

import numpy as np


def shifted(a: np.ndarray, di: int, dj: int) -> np.ndarray:
    """out[i, j] = a[i + di, j + dj]; False where i + di or j + dj is off the grid."""
    nx, ny = a.shape
    out = np.zeros_like(a)
    i0, i1 = max(0, -di), min(nx, nx - di)
    j0, j1 = max(0, -dj), min(ny, ny - dj)
    if i0 < i1 and j0 < j1:
        out[i0:i1, j0:j1] = a[i0 + di : i1 + di, j0 + dj : j1 + dj]
    return out


def reference_kernel(drivable: np.ndarray, table: dict, max_sweeps: int = 100000) -> tuple:
    """(safe [nx, ny, headings, steer_bins] bool, sweeps) from K⁰ [nx, ny, headings] and the table
    dict of ViabilityKernel.successor_table()."""
    H, S, U, M = table["headings"], table["steer_bins"], table["sub_cells"], table["modes"]
    es, ends = table["endpoint_start"], table["endpoints"].astype(int)
    cs, checks = table["check_start"], table["checks"].astype(int)
    k0 = drivable.astype(bool)
    assert k0.shape[2] == H
    kernel = np.repeat(k0[:, :, :, None], S, axis=3)
    for sweep in range(1, max_sweeps + 1):
        new = kernel.copy()
        for h in range(H):
            for s in range(S):
                keep = kernel[:, :, h, s].copy()
                for u in range(U):
                    some_mode = np.zeros_like(keep)
                    for m in range(M):
                        e = ((h * S + s) * U + u) * M + m
                        ok = np.ones_like(keep)
                        for di, dj, h2, s2 in ends[es[e] : es[e + 1]]:
                            ok &= shifted(kernel[:, :, h2, s2], di, dj)
                        for di, dj, h2 in checks[cs[e] : cs[e + 1]]:
                            ok &= shifted(k0[:, :, h2], di, dj)
                        some_mode |= ok
                    keep &= some_mode
                new[:, :, h, s] = keep
        if np.array_equal(new, kernel):
            return kernel, sweep
        kernel = new
    raise RuntimeError("reference kernel did not converge")


def kernel_array(kernel) -> np.ndarray:
    """The C++ kernel as [nx, ny, headings, steer_bins] bool."""
    return np.stack([kernel.safe_array(steer_bin=s) for s in range(kernel.steer_bins)], axis=3)
