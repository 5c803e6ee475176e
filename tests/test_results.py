"""Results folders: interruption and resume, the time series' units, the Rerun recording."""
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hipmj.config import load_config
from hipmj.runs import run_to_folder
from hipmj.output.series import read_series
from hipmj.simulate import simulate

ARGS = ["--until", "1.0", "--set", "grid.n_theta=32", "--set", "grid.n_phi=32", "--no-progress"]


def _hipmj(*args):
    return [sys.executable, "-m", "hipmj.cli", *args]


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    subprocess.run(_hipmj("run", *ARGS, "--out", str(out)), check=True, capture_output=True)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_interrupted_run_resumes_to_identical_results(reference_run, tmp_path, sig):
    """Kill a real run at a random point after its first checkpoint; `hipmj run --resume`
    must give exactly the uninterrupted run's time series (bit for bit)."""
    out = tmp_path / "run"
    proc = subprocess.Popen(_hipmj("run", *ARGS, "--out", str(out)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    t0 = time.time()
    while not (out / "checkpoint.npz").exists() and proc.poll() is None and time.time() - t0 < 120:
        time.sleep(0.02)
    delay = random.uniform(0.0, 1.5)
    time.sleep(delay)
    killed = proc.poll() is None
    if killed:
        proc.send_signal(sig)
    proc.wait(timeout=120)
    if killed and sig == signal.SIGTERM:
        s = json.loads((out / "summary.json").read_text())
        # a signal after the stepping loop lets the run finish normally
        assert s["status"] in ("interrupted", "completed"), s
        if s["status"] == "interrupted":
            assert s["resumable"]
    if killed:
        r = subprocess.run(_hipmj("run", "--resume", str(out), "--no-progress"), capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    ref = (reference_run / "series.csv").read_bytes()
    got = (out / "series.csv").read_bytes()
    assert got == ref, f"resumed series differs (signal {sig}, delay {delay:.2f} s after the first checkpoint)"
    assert not (out / "checkpoint.npz").exists()


def test_series_columns_carry_units_and_match_the_run(tmp_path):
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32"))
    s = run_to_folder(cfg, tmp_path / "r", progress=False, t_end_s=0.02)
    assert s["status"] == "completed"
    series = read_series(tmp_path / "r" / "series.csv")
    direct = simulate(cfg, t_end_s=0.02).records
    # units in the column names: um, MPa, N, m/s
    np.testing.assert_allclose(series["e_x_um"], direct["e_m"][:, 0] * 1e6, rtol=1e-14)
    np.testing.assert_allclose(series["hmin_um"], direct["hmin_m"] * 1e6, rtol=1e-14)
    np.testing.assert_allclose(series["pmax_MPa"], direct["pmax_Pa"] / 1e6, rtol=1e-14)
    np.testing.assert_array_equal(series["friction_N"], np.linalg.norm(direct["friction_N"], axis=1))
    np.testing.assert_array_equal(series["load_z_N"], direct["load_N"][:, 2])
    # physical magnitudes: micrometre films, MPa pressures
    assert 0.01 < series["hmin_um"].min() < 30.0
    assert 0.1 < series["pmax_MPa"].max() < 1e4
    # refuses to mix two runs
    from hipmj.errors import HipmjError
    with pytest.raises(HipmjError, match="--force"):
        run_to_folder(cfg, tmp_path / "r", progress=False, t_end_s=0.02)


def test_rerun_recording_holds_the_logged_entities(tmp_path):
    from rerun.chunk import RrdReader
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "output.field_interval_s=0.005"))
    run_to_folder(cfg, tmp_path / "r", progress=False, t_end_s=0.02)
    chunks = RrdReader(str(tmp_path / "r" / "run.rrd")).stream().to_chunks()
    rows = {}
    for ch in chunks:
        rows[str(ch.entity_path)] = rows.get(str(ch.entity_path), 0) + ch.num_rows
    names = {k.lstrip("/") for k in rows}
    for ent in ("cup/surface", "film/pressure_MPa", "series/hmin_um", "series/pmax_MPa", "series/friction_N"):
        assert ent in names, (ent, sorted(names))
    n = len(read_series(tmp_path / "r" / "series.csv")["time_s"])
    assert rows[[k for k in rows if k.lstrip("/") == "series/hmin_um"][0]] == n
    # a field every 5 ms over 20 ms: t = 0, 5, 10, 15 (and 20) ms
    assert 4 <= rows[[k for k in rows if k.lstrip("/") == "film/pressure_MPa"][0]] <= 5


def test_disk_full_stops_cleanly_with_what_was_written(tmp_path, monkeypatch):
    """A write failure (disk full) on the series stops the run as 'output-failed'; the rows
    written before it stay readable, nothing is NaN."""
    import errno
    from hipmj.output import series as S
    calls = {"n": 0}

    # make the file object's write fail from the second block on
    orig_init = S.SeriesWriter.__init__

    def init(self, *a, **k):
        orig_init(self, *a, **k)
        f = self._f

        class Full:
            def __init__(self, f):
                self.f = f

            def write(self, text):
                calls["n"] += 1
                if calls["n"] >= 2:   # the second block finds the disk full
                    raise OSError(errno.ENOSPC, "No space left on device")
                return self.f.write(text)

            def __getattr__(self, name):
                return getattr(self.f, name)

        self._f = Full(f)

    monkeypatch.setattr(S.SeriesWriter, "__init__", init)
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "output.rerun=false", "output.plots=false"))
    from hipmj import runs as R
    s = R.run_to_folder(cfg, tmp_path / "r", progress=False, t_end_s=1.0)
    assert s["status"] == "output-failed"
    assert "No space left" in s["message"]
    series = read_series(tmp_path / "r" / "series.csv")
    assert len(series["time_s"]) == 100          # the first block, complete
    assert np.all(np.isfinite(series["hmin_um"]))
    assert s["t_end_s"] < 1.0


def test_solver_failures_are_retried_smaller_then_reported(monkeypatch):
    """Fault injection into the film solver: a single failed solve inside a step makes the
    integrator reject and retry that step smaller (the run completes); a solver that keeps
    failing stops the run cleanly as 'solver-failed' with the time, keeping every record
    computed before."""
    from hipmj.errors import SolverError
    from hipmj.film import FilmSolver
    real = FilmSolver.solve
    calls = {"n": 0, "fail": set(), "from": 10 ** 9}

    def solve(self, *a, **k):
        calls["n"] += 1
        if calls["n"] in calls["fail"] or calls["n"] >= calls["from"]:
            raise SolverError("injected non-convergence", cycles=1, residual=1.0)
        return real(self, *a, **k)

    monkeypatch.setattr(FilmSolver, "solve", solve)
    base = ("grid.n_theta=32", "grid.n_phi=32", "initial.mode='given'", "initial.frame='grid'",
            "initial.e_um=[-15,15,0]", "bearing.material='rigid'")
    cfg = load_config(overrides=base)
    clean = simulate(cfg, t_end_s=0.05)
    n_clean = calls["n"]
    assert clean.status == "completed" and clean.rejected == 0
    # one failed stage in the middle of the run: the warm solve, its cold retry and both
    # again at the tight tolerance fail (4 calls), then the solver works again
    calls.update(n=0, fail=set(range(n_clean // 2 + 1, n_clean // 2 + 5)))
    once = simulate(cfg, t_end_s=0.05)
    assert once.status == "completed"
    assert once.rejected >= 1
    np.testing.assert_allclose(once.records["e_m"][-1], clean.records["e_m"][-1], rtol=0, atol=2e-9)
    # a solver that never recovers
    calls.update(n=0, fail=set(), **{"from": n_clean // 2})
    dead = simulate(cfg, t_end_s=0.05)
    assert dead.status == "solver-failed"
    assert "t = " in dead.message
    assert 0 < len(dead.records) < len(clean.records)
    assert np.all(np.isfinite(dead.records["hmin_m"]))
    np.testing.assert_array_equal(dead.records["e_m"], clean.records["e_m"][: len(dead.records)])


@pytest.mark.slow
def test_interrupted_compare_resumes_to_identical_results(tmp_path):
    """Ctrl-C/SIGTERM to a whole `hipmj compare` (both model processes), then
    `hipmj compare --resume DIR`: the same comparison as an uninterrupted one."""
    args = ["--preset", "paper", "--until", "0.003", "--set", "grid.n_theta=32", "--set", "grid.n_phi=32",
            "--no-progress", "--set", "output.rerun=false", "--set", "integrator.force_reuse=true"]  # its state resumes too
    ref = tmp_path / "ref"
    subprocess.run(_hipmj("compare", *args, "--out", str(ref)), capture_output=True)
    out = tmp_path / "cut"
    proc = subprocess.Popen(_hipmj("compare", *args, "--out", str(out)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    t0 = time.time()
    while not (out / "modified" / "checkpoint.npz").exists() and proc.poll() is None and time.time() - t0 < 120:
        time.sleep(0.02)
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(timeout=120)
    r = subprocess.run(_hipmj("compare", "--resume", str(out), "--no-progress"), capture_output=True, text=True)
    assert r.returncode in (0, 3), r.stderr     # 3: a model ruptured (the paper's set-up does)
    for m in ("goenka-booker", "modified"):
        assert (out / m / "series.csv").read_bytes() == (ref / m / "series.csv").read_bytes(), m
    a = json.loads((out / "comparison.json").read_text())["phases"]
    b = json.loads((ref / "comparison.json").read_text())["phases"]
    assert a == b


def test_rerun_recording_holds_the_head_eccentricity_at_each_field(tmp_path):
    """The head centre (um, grid frame) is logged with every pressure snapshot and equals the
    series row at that time; the e_* series cover every accepted step."""
    from rerun.chunk import RrdReader
    cfg = load_config(overrides=("grid.n_theta=32", "grid.n_phi=32", "output.field_interval_s=0.005"))
    run_to_folder(cfg, tmp_path / "r", progress=False, t_end_s=0.02)
    s = read_series(tmp_path / "r" / "series.csv")
    pts, field_t, ex = [], [], []
    for ch in RrdReader(str(tmp_path / "r" / "run.rrd")).stream().to_chunks():
        name = str(ch.entity_path).lstrip("/")
        rb = ch.to_record_batch()
        if name == "head/eccentricity_um":
            pts += [p[0] for p in rb.column("Points3D:positions").to_pylist()]
            field_t += [t * 1e-9 for t in rb.column("sim_time").cast("int64").to_pylist()]
        if name == "series/e_x_um":
            ex += [v[0] for v in rb.column("Scalars:scalars").to_pylist()]
    assert 4 <= len(pts) <= 5
    e_series = np.stack([s["e_x_um"], s["e_y_um"], s["e_z_um"]], axis=1)
    for t, p in zip(field_t, pts):
        k = int(np.argmin(np.abs(s["time_s"] - t)))
        assert abs(s["time_s"][k] - t) < 1e-9
        # float32 in the recording, CSV to its printed digits
        np.testing.assert_allclose(p, e_series[k], rtol=1e-6, atol=1e-6)
    assert len(ex) == len(s["time_s"])
    np.testing.assert_allclose(ex, s["e_x_um"], rtol=1e-12)
    # the installed rerun-sdk's own loader accepts the recording (what its viewer opens)
    import shutil
    import subprocess
    exe = shutil.which("rerun")
    if exe is not None:
        out = subprocess.run([exe, "rrd", "verify", str(tmp_path / "r" / "run.rrd")], capture_output=True, text=True)
        assert out.returncode == 0, out.stdout + out.stderr


def test_compare_model_folder_equals_the_single_run(tmp_path):
    """A `compare` model folder holds the same time series (bit for bit) as `hipmj run` of that
    model: on the massless elastic default the compare leaves the initial steady solve to the
    model's own run (hipmj.simulate.check_start before the folder exists), which starts from
    the same state as the single run; the run moves the head by nanometres (e changes)."""
    from dataclasses import replace
    from hipmj.runs import compare
    cfg = load_config(overrides=("grid.n_theta=16", "grid.n_phi=16", "output.rerun=false", "output.plots=false"))
    assert cfg.dynamics.mode == "massless" and cfg.bearing.material == "mom"
    compare(cfg, tmp_path / "cmp", models=("modified",), progress=False, parallel=False, t_end_s=0.004)
    run_to_folder(replace(cfg, film=replace(cfg.film, velocity_model="modified")), tmp_path / "run",
                  progress=False, t_end_s=0.004)
    a = read_series(tmp_path / "cmp" / "modified" / "series.csv")
    assert len(a["time_s"]) > 2 and np.ptp(a["e_x_um"]) > 1e-4
    assert (tmp_path / "cmp" / "modified" / "series.csv").read_bytes() == (tmp_path / "run" / "series.csv").read_bytes()
