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
    ap.add_argument("--compare-dir", default=None, help="a `hipmj compare` results folder for section 5")
    ap.add_argument("--quick", action="store_true", help="coarse grids only")
    a = ap.parse_args(argv)
    from hipmj.validate import write_report
    t0 = time.perf_counter()
    if a.compare_dir is not None and not (Path(a.compare_dir) / "comparison.json").exists():
        print(f"reproduce_paper: {a.compare_dir}/comparison.json not found", file=sys.stderr)
        return 2
    write_report(a.out, quick=a.quick, compare_dir=a.compare_dir, figures_subdir=True,
                 log=lambda s: print(s, file=sys.stderr, flush=True))
    dt = time.perf_counter() - t0
    out = Path(a.out)
    print(f"wrote {out / 'validation.md'}, {out / 'validation.json'}, {out / 'figures'}/*.png "
          f"in {dt:.0f} s ({dt / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
