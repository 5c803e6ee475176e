#!/usr/bin/env python
"""Quasi-static check (issue 13): the transient film of a finished run against the steady
EHL film at the instantaneous load and speed, along the run's last walking cycle.

At N instants spread over the last cycle (the recorded states nearest to the midpoints of
N equal parts of it) the steady balance (hipmj.equilibrium: no squeeze term, the run's grid,
bearing, fluid and velocity model) is solved at the run's own load there (the series'
load_x_N.. columns: the physiological load, grid frame) plus the head's weight
(dynamics.head_mass_kg x gravity, as the run and hipmj.api.equilibrium add it) and at the
gait's angular velocity (grid frame). Phases as in hipmj.output.summary.phase_table: stance
is the first 60 % of the cycle, swing the rest.

As Jalali-Vahid & Jin did for polyethylene cups, the steady film at the cycle-MEAN load and
mean speed is set against the transient cycle-mean hmin: mean load = the time-weighted mean
load vector over the cycle (plus the weight); mean speed = the time-weighted mean of |omega|
about the dominant rotation axis (the principal axis of the time integral of omega omega^T,
i.e. flexion-extension for walking), since the signed mean of a reversing rotation is ~0.

A steady solve that fails (the steady EHL solver's limits at high load on coarse grids) is a
row that says so; the means are then over the instants that solved, and say how many.

    python scripts/quasi_static_ehl.py RUN_DIR [--points N] [--out FILE]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

#: share of the cycle that is stance (hipmj.output.summary.phase_table's default)
STANCE_FRACTION = 0.6


def cycle_start_s(series: dict, period_s: float, summary: dict | None) -> float:
    """Start (s) of the run's last complete cycle: the summary's report cycle (cycles counted
    from t = 0 as phase_table does), else the last cycle the series covers whole."""
    t = np.asarray(series["time_s"], float)
    if summary is not None and "report_cycle_index" in summary:
        k = int(summary["report_cycle_index"]) + int(round(float(summary.get("t_start_s", 0.0)) / period_s))
    else:
        k = int(math.floor(t[-1] / period_s + 1e-9)) - 1
    t0 = k * period_s
    if k < 0 or t[0] > t0 + 1e-9 * period_s or t[-1] < t0 + period_s * (1.0 - 1e-9):
        from hipmj.errors import ConfigError
        raise ConfigError("RUN_DIR", f"the series ({t[0]:g}-{t[-1]:g} s) does not cover a whole cycle of "
                          f"{period_s:g} s", "give a run folder of a run that completed at least one cycle")
    return t0


def pick_instants(t, t0: float, period_s: float, points: int) -> np.ndarray:
    """Indices of the recorded states nearest to the midpoints of `points` equal parts of the
    cycle [t0, t0 + period_s) (distinct, in time order)."""
    t = np.asarray(t, float)
    targets = t0 + (np.arange(points) + 0.5) / points * period_s
    idx = np.unique(np.abs(t[None, :] - targets[:, None]).argmin(axis=1))
    return idx


def mean_operating_point(series: dict, loading, t0: float, period_s: float, weight_N):
    """(mean load incl. weight (N), mean-speed omega (rad/s), grid frame) over [t0, t0 + period_s)."""
    from hipmj.output.summary import clip_series, time_weighted_mean
    t = np.asarray(series["time_s"], float)
    W = np.array([time_weighted_mean(*clip_series(t, series[f"load_{a}_N"], t0, t0 + period_s)) for a in "xyz"])
    ts = np.linspace(t0, t0 + period_s, 2001)
    om = np.array([loading.omega(x) for x in ts])
    M = np.einsum("ki,kj->ij", om, om)            # ~ the time integral of omega omega^T
    axis = np.linalg.eigh(M)[1][:, -1]
    axis = axis if om.mean(axis=0) @ axis >= 0.0 else -axis
    speed = time_weighted_mean(ts, np.linalg.norm(om, axis=1))
    return W + weight_N, speed * axis


def steady_point(cfg, W, omega, solver):
    """(hmin_m, pmax_Pa, None) of the steady balance, or (nan, nan, why) when it fails."""
    import hipmj
    from hipmj.errors import HipmjError
    try:
        eq = hipmj.equilibrium(cfg, load_N=W, omega_radps=omega, solver=solver)
    except HipmjError as ex:
        return math.nan, math.nan, f"{type(ex).__name__}: {str(ex).splitlines()[0][:160]}"
    return float(eq.film.hmin_m), float(eq.film.pmax_Pa), None


def quasi_static(cfg, series: dict, period_s: float, t0: float, points: int = 12, loading=None, progress=None):
    """The comparison along the cycle [t0, t0 + period_s). `loading`: the run's (default: the
    config's gait). Returns a dict: rows (t_s, phase, load_N, hmin/pmax transient and steady
    in um/MPa, ratios transient/steady, failure), means, mean_load (JVJ's comparison)."""
    from hipmj.ehl import film_solver
    from hipmj.output.summary import clip_series, time_weighted_mean
    from hipmj.simulate import Loading
    loading = Loading(cfg) if loading is None else loading
    weight_N = cfg.dynamics.head_mass_kg * loading.to_grid(cfg.dynamics.gravity_anatomical_mps2)
    solver = film_solver(cfg, False)
    t = np.asarray(series["time_s"], float)
    rows = []
    for i in pick_instants(t, t0, period_s, points):
        W = np.array([series[f"load_{a}_N"][i] for a in "xyz"], float) + weight_N
        hs, ps, why = steady_point(cfg, W, loading.omega(t[i]), solver)
        ht, pt = float(series["hmin_um"][i]), float(series["pmax_MPa"][i])
        rows.append(dict(t_s=float(t[i]), phase="stance" if (t[i] - t0) < STANCE_FRACTION * period_s else "swing",
                         load_N=float(np.linalg.norm(W)), hmin_transient_um=ht, hmin_steady_um=hs * 1e6,
                         hmin_ratio=ht / (hs * 1e6), pmax_transient_MPa=pt, pmax_steady_MPa=ps * 1e-6,
                         pmax_ratio=pt / (ps * 1e-6), failure=why))
        if progress is not None:
            progress(rows[-1])
    ok = [r for r in rows if r["failure"] is None]
    mean = lambda key, rs: float(np.mean([r[key] for r in rs])) if rs else math.nan
    means = dict(solved=len(ok), points=len(rows),
                 hmin_transient_cycle_um=time_weighted_mean(*clip_series(t, series["hmin_um"], t0, t0 + period_s)),
                 pmax_transient_cycle_MPa=time_weighted_mean(*clip_series(t, series["pmax_MPa"], t0, t0 + period_s)),
                 **{f"{k}_points": mean(k, ok) for k in ("hmin_transient_um", "hmin_steady_um",
                                                         "pmax_transient_MPa", "pmax_steady_MPa")})
    # is the transient film periodic? its time-weighted mean hmin in every whole cycle the series covers
    k0 = int(math.ceil(t[0] / period_s - 1e-9))
    per_cycle = [time_weighted_mean(*clip_series(t, series["hmin_um"], k * period_s, (k + 1) * period_s))
                 for k in range(k0, int(math.floor(t[-1] / period_s + 1e-9)))]
    means["hmin_transient_per_cycle_um"] = per_cycle
    Wm, om = mean_operating_point(series, loading, t0, period_s, weight_N)
    hs, ps, why = steady_point(cfg, Wm, om, solver)
    mean_load = dict(load_N=Wm.tolist(), load_magnitude_N=float(np.linalg.norm(Wm)), omega_radps=om.tolist(),
                     speed_radps=float(np.linalg.norm(om)), hmin_steady_um=hs * 1e6, pmax_steady_MPa=ps * 1e-6,
                     failure=why, hmin_ratio=means["hmin_transient_cycle_um"] / (hs * 1e6))
    return dict(t0_s=t0, period_s=period_s, rows=rows, means=means, mean_load=mean_load)


def _f(x, fmt):
    return "n/a" if not np.isfinite(x) else format(x, fmt)


def markdown(res: dict, run_dir: str = "") -> str:
    """The comparison as a markdown table and two summary lines."""
    t0, P = res["t0_s"], res["period_s"]
    out = [f"Run {run_dir}, last cycle {t0:g}-{t0 + P:g} s; transient = the run's film, steady = the steady "
           "EHL balance at the same load and angular velocity (no squeeze); ratio = transient / steady.", "",
           "| t (s) | phase | \\|W\\| (N) | hmin transient (um) | hmin steady (um) | ratio | pmax transient (MPa) "
           "| pmax steady (MPa) | ratio |", "|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        tail = ([_f(r["hmin_steady_um"], ".4g"), _f(r["hmin_ratio"], ".3g"), _f(r["pmax_transient_MPa"], ".4g"),
                 _f(r["pmax_steady_MPa"], ".4g"), _f(r["pmax_ratio"], ".3g")] if r["failure"] is None else
                [f"failed ({r['failure']})", "-", _f(r["pmax_transient_MPa"], ".4g"), "failed", "-"])
        out.append("| " + " | ".join([f"{r['t_s']:.4f}", r["phase"], f"{r['load_N']:.0f}",
                                      _f(r["hmin_transient_um"], ".4g")] + tail) + " |")
    m, j = res["means"], res["mean_load"]
    out += ["", f"Means at the {m['points']} instants ({m['solved']} steady solves succeeded; means over those): "
                f"hmin transient {_f(m['hmin_transient_um_points'], '.4g')} um, steady "
                f"{_f(m['hmin_steady_um_points'], '.4g')} um; pmax transient {_f(m['pmax_transient_MPa_points'], '.4g')} "
                f"MPa, steady {_f(m['pmax_steady_MPa_points'], '.4g')} MPa. Transient cycle means (time-weighted, "
                f"all records): hmin {_f(m['hmin_transient_cycle_um'], '.4g')} um, pmax "
                f"{_f(m['pmax_transient_cycle_MPa'], '.4g')} MPa. Transient mean hmin per cycle of the run (um): "
                + ", ".join(_f(x, ".4g") for x in m["hmin_transient_per_cycle_um"]) + ".",
            "", f"Jalali-Vahid & Jin's comparison: steady film at the cycle-mean load |W| = {j['load_magnitude_N']:.0f} N "
                f"and mean speed |omega| = {j['speed_radps']:.3g} rad/s: "
            + (f"hmin {_f(j['hmin_steady_um'], '.4g')} um, pmax {_f(j['pmax_steady_MPa'], '.4g')} MPa; transient "
               f"cycle-mean hmin / this = {_f(j['hmin_ratio'], '.3g')}." if j["failure"] is None
               else f"the steady solve failed ({j['failure']})."), ""]
    return "\n".join(out)


def main(argv=None) -> int:
    from hipmj.config import load_config
    from hipmj.errors import ConfigError, HipmjError
    from hipmj.output.series import json_text, read_series
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", metavar="RUN_DIR", help="a finished run folder (series.csv, config.toml)")
    ap.add_argument("--points", type=int, default=12, help="instants along the last cycle (default 12)")
    ap.add_argument("--out", help="write the markdown table here too (and the numbers, strict JSON, NaN as null, to FILE with .json)")
    a = ap.parse_args(argv)
    run = Path(a.run_dir)
    try:
        if not 1 <= a.points <= 1000:
            raise ConfigError("--points", f"{a.points} instants", "give 1 to 1000 (12 is the default)")
        for name in ("series.csv", "config.toml"):
            if not (run / name).is_file():
                raise ConfigError("RUN_DIR", f"{run / name} not found", "give the folder of a finished hipmj run")
        cfg = load_config(str(run / "config.toml"))
        series = read_series(run / "series.csv")
        summary = json.loads((run / "summary.json").read_text()) if (run / "summary.json").is_file() else None
        from hipmj.simulate import Loading
        loading = Loading(cfg)
        period = float(summary["period_s"]) if summary and summary.get("period_s") else loading.period_s
        t0 = cycle_start_s(series, period, summary)
        res = quasi_static(cfg, series, period, t0, a.points, loading,
                           progress=lambda r: print(f"  t = {r['t_s']:.4f} s: steady hmin {r['hmin_steady_um']:.4g} um"
                                                    + (f" ({r['failure']})" if r["failure"] else ""), file=sys.stderr))
    except HipmjError as ex:
        print(f"error: {ex}", file=sys.stderr)
        return 2
    text = markdown(res, str(run))
    print(text)
    if a.out:
        Path(a.out).write_text(text + "\n", encoding="utf-8")
        if Path(a.out).suffix != ".json":
            Path(a.out).with_suffix(".json").write_text(json_text(res) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
