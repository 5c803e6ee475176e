#!/usr/bin/env python
"""Benchmark of the half-space deformation operator (hipmj.elastic): build time, kernel
memory and the cost of one apply (w = K p) at 64, 128, 256 for both backends, with the
high phi frequencies banded (the default, operators.BAND_TOL) and exact (band_tol = 0): the
entries kept, the banded apply's error against the exact one, and the growth with N. Every
row measured in this run; prints one Markdown table.

    python scripts/bench_elastic.py            # 64, 128, 256
    python scripts/bench_elastic.py --quick    # 64 and 128
"""
from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np

from hipmj.elastic import HalfSpaceOperator
from hipmj.grid import CupGrid


def time_apply(op, p, w, repeats):
    op.apply(0, p, w)  # compile / warm
    best = math.inf
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(repeats):
            op.apply(0, p, w)
        best = min(best, (time.perf_counter() - t) / repeats)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    sizes = (64, 128) if args.quick else (64, 128, 256)
    rows = []
    for n in sizes:
        g = CupGrid(n, n, math.pi / 4, 1)
        t = time.perf_counter()
        op = HalfSpaceOperator(g, 0.014, 126e9)
        build = time.perf_counter() - t
        rng = np.random.default_rng(0)
        p = rng.random(g.shape) * 1e7
        p[0], p[-1], p[:, 0], p[:, -1] = 0.0, 0.0, 0.0, 0.0
        p = p.ravel()
        w = np.empty_like(p)
        exact = HalfSpaceOperator(g, 0.014, 126e9, band_tol=0.0)
        times = {}
        repeats = max(3, int(2e6 / n ** 3))
        for backend in HalfSpaceOperator.BACKENDS:
            op.backend = exact.backend = backend
            times[backend] = time_apply(op, p, w, repeats)
            times[backend + " exact"] = time_apply(exact, p, w, repeats)
        op.backend = exact.backend = "numba"
        w0 = np.empty_like(p)
        exact.apply(0, p, w0)
        op.apply(0, p, w)
        err = float(np.abs(w - w0).max() / np.abs(w0).max())
        full = HalfSpaceOperator(CupGrid.full_depth(n, n, math.pi / 4), 0.014, 126e9)
        rows.append((n, build, op.memory_bytes(), times, full.memory_bytes(), full.levels, op.band_fraction(), err))
    print(f"Host: {platform.processor() or platform.machine()}, numpy {np.__version__}")
    names = list(rows[0][3])
    print("| N | build (s) | kernel memory (MB) | all levels (MB) | entries kept | error vs exact | "
          + " | ".join(f"apply {b} (ms)" for b in names) + " | dense matrix (MB) |")
    print("|---" * (7 + len(names)) + "|")
    for n, build, mem, times, mem_all, levels, kept, err in rows:
        dense = ((n + 1) ** 2) ** 2 * 8 / 1e6
        print(f"| {n} | {build:.2f} | {mem / 1e6:.1f} | {mem_all / 1e6:.1f} ({levels} levels) | {kept:.3f} | {err:.1e} | "
              + " | ".join(f"{times[b] * 1e3:.3f}" for b in names) + f" | {dense:.0f} |")
    for b in names:
        g = [math.log2(rows[k + 1][3][b] / rows[k][3][b]) for k in range(len(rows) - 1)]  # noqa: E501
        print(f"growth exponent per doubling, {b}: " + ", ".join(f"{x:.2f}" for x in g))


if __name__ == "__main__":
    main()
