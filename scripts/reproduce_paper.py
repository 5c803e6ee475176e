#!/usr/bin/env python
"""Regenerate the validation report from scratch into docs/:

    docs/validation.md, docs/validation.json, docs/figures/*.png

Runs the full (non-quick) `hipmj validate` (about 5-15 minutes on two cores). With
``--compare-dir DIR`` (a `hipmj compare` results folder) section 5 checks the paper's
qualitative four-cycle claims on it. ``--quick`` for a first look (coarse grids).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "docs"), help="folder for validation.md/.json and figures/")
    ap.add_argument("--compare-dir", action="append", default=None,
                    help="existing `hipmj compare` results folder(s) for section 5 (repeatable); "
                         "default: run both comparisons now")
    ap.add_argument("--no-compare", action="store_true", help="skip section 5")
    ap.add_argument("--paper-until", type=float, default=0.03,
                    help="simulated end time of the paper-model comparison, s (default 0.03, about a "
                         "minute; its inertial steps of ~5 us make the four cycles, 4.4, take about 1.5 h)")
    ap.add_argument("--quick", action="store_true", help="coarse grids only")
    a = ap.parse_args(argv)
    from hipmj.validate import write_report
    t0 = time.perf_counter()
    dirs = a.compare_dir
    if dirs is None and not a.no_compare:
        # the two four-cycle comparisons: the physical default and the paper's own model
        from hipmj.config import load_config
        from hipmj.runs import compare
        dirs = []
        # the paper's rigid surfaces in both (the default bearing is mom since the transient
        # EHL film; its validation is docs/validation_ehl.md)
        for preset, name in (("default", "compare-massless-squeeze"), ("paper", "compare-paper")):
            d = ROOT / "results" / name
            print(f"reproduce_paper: hipmj compare --preset {preset} --set bearing.material=rigid -> {d}",
                  file=sys.stderr, flush=True)
            compare(load_config(preset=preset, overrides=('bearing.material="rigid"',)), d, force=True,
                    progress=False, t_end_s=a.paper_until if preset == "paper" else None)
            dirs.append(str(d))
    for d in dirs or []:
        if not (Path(d) / "comparison.json").exists():
            print(f"reproduce_paper: {d}/comparison.json not found", file=sys.stderr)
            return 2
    write_report(a.out, quick=a.quick, compare_dir=dirs, figures_subdir=True,
                 log=lambda s: print(s, file=sys.stderr, flush=True))
    dt = time.perf_counter() - t0
    out = Path(a.out)
    print(f"wrote {out / 'validation.md'}, {out / 'validation.json'}, {out / 'figures'}/*.png "
          f"in {dt:.0f} s ({dt / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
