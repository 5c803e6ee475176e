"""hipmj sweep: SWEEP.toml parsing and validation, case ids, the summary table, execution on
a local process pool and on a Dask LocalCluster (same numbers as runs one by one), failed
cases, --resume."""
from __future__ import annotations

import copy
import csv
import json
import math

import pytest

from hipmj import sweep as S
from hipmj.config import config_from_dict
from hipmj.errors import ConfigError, HipmjError
from hipmj.runs import run_to_folder

UNTIL = 0.004  # s of simulated time: a few steps per case

BASE = {
    "grid": {"n_theta": 16, "n_phi": 16},
    "output": {"rerun": False, "plots": False},
    "sweep": {"name": "tiny", "mode": "factorial", "until_s": UNTIL,
              "parameters": {"geometry.c_m": [2e-5, 3e-5],
                             "film.velocity_model": ["goenka-booker", "modified"]}},
}
NUMBERS = ["hmin_min_um", "pmax_max_MPa"] + [f"{p}_friction_{q}_N" for p in ("cycle", "stance", "swing")
                                             for q in ("peak", "mean")]


def _sweep(**over):
    d = copy.deepcopy(BASE)
    for k, v in over.items():
        if k == "parameters":
            d["sweep"]["parameters"] = v
        elif k in d["sweep"] or k in ("mode", "until_s", "name"):
            d["sweep"][k] = v
        else:
            d[k] = v
    return S.sweep_from_dict(d)


def _same(a, b):
    # a missing value is NaN in memory and null (None) once written as strict JSON
    if a is None or b is None:
        return all(x is None or (isinstance(x, float) and math.isnan(x)) for x in (a, b))
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The four cases of BASE run one by one with run_to_folder: case_id -> summary."""
    sw = _sweep()
    root = tmp_path_factory.mktemp("serial")
    out = {}
    for c in sw.cases:  # configs built here independently of the sweep's own expansion
        cfg = config_from_dict({"grid": BASE["grid"], "output": BASE["output"],
                                "geometry": {"c_m": c.params["geometry.c_m"]},
                                "film": {"velocity_model": c.params["film.velocity_model"]}})
        out[c.case_id] = run_to_folder(cfg, root / c.case_id, progress=False, t_end_s=UNTIL)
    return out


def _check_against_serial(res, serial):
    assert res["n_cases"] == 4 and res["counts"] == {"completed": 4} and res["all_completed"]
    rows = {r["case_id"]: r for r in res["rows"]}
    assert set(rows) == set(serial)
    for cid, s in serial.items():
        r = rows[cid]
        ref = dict(hmin_min_um=s["hmin_min_um"], pmax_max_MPa=s["pmax_max_MPa"])
        for p in ("cycle", "stance", "swing"):
            for q in ("peak", "mean"):
                ref[f"{p}_friction_{q}_N"] = s["phases"][p][f"friction_{q}_N"]
        for k, v in ref.items():
            assert _same(r[k], v), (cid, k, r[k], v)
        assert r["t_end_s"] == pytest.approx(UNTIL, abs=1e-12)
    # the parameters were really applied: the smaller clearance carries a thicker film here
    by = {(r["geometry.c_m"], r["film.velocity_model"]): r for r in rows.values()}
    assert by[(2e-5, "modified")]["hmin_min_um"] > by[(3e-5, "modified")]["hmin_min_um"] + 0.1
    assert by[(2e-5, "goenka-booker")]["hmin_min_um"] != by[(2e-5, "modified")]["hmin_min_um"]


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_local_pool_matches_serial_runs(tmp_path, serial):
    res = S.run_sweep(_sweep(), tmp_path / "out", workers=2, local_pool=True, progress=False)
    assert res["executor"].startswith("process-pool")
    _check_against_serial(res, serial)
    out = tmp_path / "out"
    # the CSV round-trips the numbers exactly
    rows = {r["case_id"]: r for r in _read_csv(out / "summary.csv")}
    for cid, s in serial.items():
        assert float(rows[cid]["hmin_min_um"]) == s["hmin_min_um"]
        assert float(rows[cid]["pmax_max_MPa"]) == s["pmax_max_MPa"]
        assert rows[cid]["status"] == "completed"
    # each case folder is a full run with its own config
    c = _sweep().cases[2]
    assert (out / "cases" / c.case_id / "series.csv").exists()
    assert "c_m = 3e-05" in (out / "cases" / c.case_id / "config.toml").read_text()
    assert sorted(p.name for p in (out / "plots").iterdir()) == ["film.velocity_model.png", "geometry.c_m.png"]
    if S._have_pyarrow():
        import pyarrow.parquet as pq
        t = pq.read_table(out / "summary.parquet").to_pydict()
        assert t["pmax_max_MPa"] == [r["pmax_max_MPa"] for r in res["rows"]]
        assert t["film.velocity_model"] == ["goenka-booker", "modified"] * 2
    js = json.loads((out / "summary.json").read_text())
    assert js["counts"] == {"completed": 4}


def test_dask_local_cluster_matches_serial_runs(tmp_path, serial):
    pytest.importorskip("distributed")
    res = S.run_sweep(_sweep(), tmp_path / "out", workers=2, progress=False, plots=False)
    assert res["executor"] == "dask:LocalCluster(2 workers)"
    _check_against_serial(res, serial)


def test_failed_cases_recorded_and_others_complete(tmp_path, monkeypatch, capsys):
    """zip: case 1's film solver cannot converge in the start-up equilibrium (an exception,
    'failed'); case 3 starts from a given state and fails inside the run ('solver-failed').
    Also: without Dask the sweep falls back to the local process pool."""
    from hipmj.cli import main

    def no_dask():
        raise ImportError("no dask here")
    monkeypatch.setattr(S, "_import_distributed", no_dask)
    plotted = []
    monkeypatch.setattr(S, "plot_sweep", lambda sw, rows, out: plotted.append(len(rows)) or [])
    params = {"geometry.c_m": [2e-5, 2e-5, 3e-5, 3e-5], "solver.tol": [1e-8, 1e-14, 1e-8, 1e-14],
              "solver.max_cycles": [60, 1, 60, 1],
              "initial.mode": ["equilibrium", "equilibrium", "equilibrium", "given"],
              "initial.e_um": [[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 10]]}
    lines = ['[grid]', 'n_theta = 16', 'n_phi = 16', '[output]', 'rerun = false', 'plots = false',
             '[bearing]', 'material = "rigid"', '[sweep]', 'name = "fail"', 'mode = "zip"', f'until_s = {UNTIL}', '[sweep.parameters]']
    lines += [f'"{k}" = {json.dumps(v)}' for k, v in params.items()]
    f = tmp_path / "SWEEP.toml"
    f.write_text("\n".join(lines) + "\n")
    rc = main(["sweep", str(f), "--out", str(tmp_path / "out"), "--workers", "2", "--no-progress"])
    assert rc == 3
    res = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert res["executor"].startswith("process-pool")
    assert plotted == [4]  # the summary plots get every case, failed ones included
    st = [r["status"] for r in res["rows"]]
    assert st == ["completed", "failed", "completed", "solver-failed"]
    assert "did not converge" in res["rows"][1]["message"]
    assert "did not converge" in res["rows"][3]["message"]
    assert res["rows"][1]["hmin_min_um"] is None
    for i in (0, 2):
        assert 0.1 < res["rows"][i]["hmin_min_um"] < 30.0
    assert res["counts"] == {"completed": 2, "failed": 1, "solver-failed": 1}
    csv_rows = _read_csv(tmp_path / "out" / "summary.csv")
    assert [r["status"] for r in csv_rows] == st
    assert json.loads(csv_rows[3]["initial.e_um"]) == [0, 0, 10]
    out = capsys.readouterr().out
    assert "1 failed" in out and "solver-failed" in out


def test_resume_reruns_only_unfinished_cases(tmp_path):
    sw = _sweep()
    out = tmp_path / "out"
    first = S.run_sweep(sw, out, workers=2, local_pool=True, progress=False, plots=False)
    ids = [c.case_id for c in sw.cases]
    # a crash: case 1 never wrote its summary, case 3 was interrupted
    (out / "cases" / ids[1] / "summary.json").unlink()
    p3 = out / "cases" / ids[3] / "summary.json"
    s3 = json.loads(p3.read_text())
    s3["status"] = "interrupted"
    p3.write_text(json.dumps(s3))
    mt = {i: (out / "cases" / i / "series.csv").stat().st_mtime_ns for i in ids}
    with pytest.raises(HipmjError, match="not empty"):
        S.run_sweep(sw, out, local_pool=True, progress=False)
    res = S.run_sweep(sw, out, workers=2, local_pool=True, resume=True, progress=False, plots=False)
    assert (res["ran"], res["skipped"]) == (2, 2)
    for i in (ids[0], ids[2]):
        assert (out / "cases" / i / "series.csv").stat().st_mtime_ns == mt[i]
    for i in (ids[1], ids[3]):
        assert (out / "cases" / i / "series.csv").stat().st_mtime_ns > mt[i]
    assert res["counts"] == {"completed": 4}
    for a, b in zip(first["rows"], res["rows"]):
        assert all(_same(a[k], b[k]) for k in NUMBERS)
    again = S.run_sweep(sw, out, local_pool=True, resume=True, progress=False, plots=False)
    assert (again["ran"], again["skipped"]) == (0, 4)
    # a changed base config makes every case stale (a thicker film than the base's: these
    # cases take ~1 s each; at 0.25 Pa s the thinner film made them ~20 s)
    changed = S.sweep_from_dict(copy.deepcopy(BASE) | {"fluid": {"mu_Pas": 0.6}})
    assert [c.case_id for c in changed.cases] == ids
    res = S.run_sweep(changed, out, workers=2, local_pool=True, resume=True, progress=False, plots=False)
    assert res["ran"] == 4


def test_expansion_ranges_zip_and_case_ids():
    sw = _sweep(parameters={"geometry": {"c_m": {"start": 1e-5, "stop": 1e-4, "num": 3, "log": True}},
                            "grid.n_theta": {"start": 16, "stop": 32, "num": 2}})
    assert sw.parameters["geometry.c_m"] == pytest.approx([1e-5, 10 ** -4.5, 1e-4], rel=1e-14)
    assert sw.parameters["grid.n_theta"] == [16, 32] and isinstance(sw.parameters["grid.n_theta"][0], int)
    assert len(sw.cases) == 6
    assert sw.cases[5].cfg.grid.n_theta == 32 and sw.cases[5].cfg.geometry.c_m == 1e-4
    assert sw.cases[5].cfg.grid.n_phi == 16  # the base
    lin = _sweep(parameters={"fluid.mu_Pas": {"start": 0.1, "stop": 0.5, "num": 5}})
    assert lin.parameters["fluid.mu_Pas"] == [0.1, 0.2, 0.3, 0.4, 0.5]  # exactly, no round-off
    z = _sweep(mode="zip", parameters={"geometry.c_m": [2e-5, 3e-5], "fluid.mu_Pas": [0.1, 0.2]})
    assert [(c.cfg.geometry.c_m, c.cfg.fluid.mu_Pas) for c in z.cases] == [(2e-5, 0.1), (3e-5, 0.2)]
    a, b = _sweep(), _sweep()
    ids = [c.case_id for c in a.cases]
    assert ids == [c.case_id for c in b.cases] and len(set(ids)) == 4
    assert [i.split("-")[0] for i in ids] == ["000", "001", "002", "003"]
    assert ids[0] != [c.case_id for c in _sweep(parameters={"geometry.c_m": [2.5e-5]}).cases][0]
    d = copy.deepcopy(BASE) | {"preset": "paper"}
    d["sweep"]["parameters"] = {"film.velocity_model": ["goenka-booker", "modified"]}
    p = S.sweep_from_dict(d)
    assert p.cases[0].cfg.dynamics.mode == "inertial" and p.cases[0].cfg.grid.n_theta == 16


@pytest.mark.parametrize("mutate, field, words", [
    (lambda d: d["sweep"]["parameters"].update({"geometry.nope": [1]}), "geometry.nope", "unknown key"),
    (lambda d: d["sweep"]["parameters"].update({"bogus.c_m": [1]}), "bogus.c_m", "unknown section"),
    (lambda d: d["sweep"]["parameters"].update({"geometry.c_m": []}), "geometry.c_m", "empty"),
    (lambda d: d["sweep"]["parameters"].update({"geometry.c_m": 3e-5}), "geometry.c_m", "list"),
    (lambda d: d["sweep"]["parameters"].update({"geometry.c_m": [2e-5, -1.0]}), "geometry.c_m", "case 002"),
    (lambda d: d["sweep"]["parameters"].update({"film.velocity_model": ["goenka-booker", "nonesuch"]}),
     "film.velocity_model", "case 00"),
    (lambda d: d["sweep"]["parameters"].update({"fluid.mu_Pas": {"start": 0.1, "stop": 1}}), "fluid.mu_Pas", "num"),
    (lambda d: d["sweep"]["parameters"].update({"fluid.mu_Pas": {"start": 0, "stop": 1, "num": 3, "log": True}}),
     "fluid.mu_Pas", "logarithmic"),
    (lambda d: d["sweep"].update({"mode": "zip"}) or d["sweep"]["parameters"].update({"fluid.mu_Pas": [0.1]}),
     "fluid.mu_Pas", "same length"),
    (lambda d: d["sweep"].update({"mode": "grid"}), "sweep.mode", "unknown mode"),
    (lambda d: d["sweep"].update({"colour": 1}), "sweep.colour", "unknown key"),
    (lambda d: d["sweep"].update({"parameters": {}}), "sweep.parameters", "no parameters"),
    (lambda d: d["sweep"].update({"until_s": -1}), "sweep.until_s", "positive"),
    (lambda d: d.pop("sweep"), "sweep", "no [sweep]"),
    (lambda d: d.update({"preset": "nope"}), "preset", "unknown preset"),
    (lambda d: d["grid"].update({"n_thet": 16}), "grid.n_thet", "unknown key"),
])
def test_bad_sweep_input_names_the_key(mutate, field, words):
    d = copy.deepcopy(BASE)
    mutate(d)
    with pytest.raises(ConfigError) as ei:
        S.sweep_from_dict(d)
    assert field in ei.value.field, (ei.value.field, str(ei.value))
    assert words in str(ei.value)


def test_bad_file_via_cli_exits_2_before_any_work(tmp_path, capsys):
    from hipmj.cli import main
    f = tmp_path / "s.toml"
    f.write_text('[sweep]\nname = "x"\n[sweep.parameters]\n"geometry.c_m" = [2e-5, 1.0]\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), "--local-pool"]) == 2
    err = capsys.readouterr().err
    assert "geometry.c_m" in err and "case 001" in err
    assert not (tmp_path / "o").exists()
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2


def test_table_without_pyarrow(tmp_path, monkeypatch):
    monkeypatch.setattr(S, "_have_pyarrow", lambda: False)
    rows = [{"case_id": "000-x", "a": 1.5, "status": "completed"}, {"case_id": "001-y", "a": None, "status": "failed"}]
    res = S.write_summary_table(rows, ["case_id", "a", "status"], tmp_path)
    assert res["parquet"] is None and "pyarrow" in res["parquet_note"]
    assert not (tmp_path / "summary.parquet").exists()
    assert (tmp_path / "summary.csv").read_text() == "case_id,a,status\n000-x,1.5,completed\n001-y,,failed\n"


def test_resume_continues_an_interrupted_case_from_its_checkpoint(tmp_path, monkeypatch):
    """A case stopped after 3 steps (as by SIGTERM: flag, checkpoint, status 'interrupted')
    is continued from its checkpoint by --resume and ends bit-identical to a straight run."""
    import hipmj.runs as R
    sw = _sweep(parameters={"geometry.c_m": [2e-5, 3e-5]})
    out = tmp_path / "out"
    first = S.run_sweep(sw, out, workers=2, local_pool=True, progress=False, plots=False)
    case = sw.cases[1]
    d = out / "cases" / case.case_id
    ref_series = (d / "series.csv").read_text()

    class StopAfter3:
        def __init__(self):
            self.n = 0

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def __call__(self):
            self.n += 1
            return self.n >= 3

    with monkeypatch.context() as m:
        m.setattr(R, "StopOnSignal", StopAfter3)
        s = run_to_folder(case.cfg, d, force=True, progress=False, t_end_s=UNTIL)
    assert s["status"] == "interrupted" and (d / "checkpoint.npz").exists()
    assert s["t_end_s"] < UNTIL
    res = S.run_sweep(sw, out, workers=2, local_pool=True, resume=True, progress=False, plots=False)
    assert (res["ran"], res["skipped"], res["resumed_from_checkpoint"]) == (1, 1, 1)
    assert res["counts"] == {"completed": 2}
    assert (d / "series.csv").read_text() == ref_series
    for a, b in zip(first["rows"], res["rows"]):
        assert all(_same(a[k], b[k]) for k in NUMBERS)
