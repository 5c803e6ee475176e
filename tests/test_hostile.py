"""The fast subset of scripts/hostile_battery.py, run in this process: every bad-input case
that starts no simulation must exit 2 with `hipmj: error: <field>: ... (fix: ...)`, name the
expected field, create no results folder and change no file that was there (the battery's
own criteria). Plus property tests: junk overrides and negative vectors never crash the CLI.
"""
from __future__ import annotations

import importlib.util
import io
import json
import os
import sys
from contextlib import redirect_stdout
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hipmj.cli import join_negative_values, main

_SPEC = importlib.util.spec_from_file_location(
    "hostile_battery", Path(__file__).resolve().parent.parent / "scripts" / "hostile_battery.py")
H = importlib.util.module_from_spec(_SPEC)
sys.modules["hostile_battery"] = H
_SPEC.loader.exec_module(H)

FAST = [c for c in H.cases() if c.fast and c.argv is not None and c.expect == "error"]
MODELS = [c for c in H.cases() if c.py is not None and c.name.startswith("MJCF")]


def test_the_battery_has_at_least_100_cases_and_80_fast_ones():
    assert len(H.cases()) >= 100
    assert len(FAST) >= 80


@pytest.mark.parametrize("case", FAST, ids=[c.name for c in FAST])
def test_fast_hostile_case_is_clean(case, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    if case.setup:
        case.setup(tmp_path)
    before = H.snapshot(tmp_path)
    try:
        rc = main(list(case.argv))       # an uncaught exception fails the test: a traceback
    except SystemExit as ex:             # argparse's own errors on malformed flags
        rc = ex.code
    cap = capsys.readouterr()
    res = H.Result(rc, cap.out, cap.err)
    probs = H.common_problems(tmp_path, res, before) + H.error_problems(case, tmp_path, res, before)
    assert not probs, (case.name, probs, cap.err[-400:])


@pytest.mark.parametrize("case", MODELS, ids=[c.name for c in MODELS])
def test_mjcf_that_pushes_the_head_is_refused(case):
    buf = io.StringIO()
    with redirect_stdout(buf):
        exec(compile(case.py, case.name, "exec"), {})
    assert buf.getvalue().startswith("OK "), buf.getvalue()


def test_bundled_model_still_loads():
    from hipmj.model import load_model
    assert load_model().head_mass() == pytest.approx(0.1)


@pytest.mark.parametrize("argv, want", [
    (["film", "--e", "-19,19,0"], ["film", "--e=-19,19,0"]),
    (["equilibrium", "--load", "-153.6,471.5,66.6", "--omega", "0,0,-2"],
     ["equilibrium", "--load=-153.6,471.5,66.6", "--omega", "0,0,-2"]),
    (["run", "--until", "-1", "--force"], ["run", "--until=-1", "--force"]),
    (["film", "--e", "-1e-3,0,0"], ["film", "--e=-1e-3,0,0"]),
    (["run", "--out", "-x"], ["run", "--out", "-x"]),                  # not a number: left alone
    (["film", "--", "--e", "-1,0,0"], ["film", "--", "--e", "-1,0,0"]),
])
def test_join_negative_values(argv, want):
    assert join_negative_values(argv) == want


def test_film_accepts_negative_vectors_in_both_forms(capsys):
    """--e -19,19,0 and --e=-19,19,0 give the same film (the mirror of +19,-19,0 through
    the z axis gives the same |F| on a grid symmetric in phi only approximately: compare
    the two spellings exactly instead)."""
    outs = []
    for argv in (["--e", "-19,19,0"], ["--e=-19,19,0"]):
        assert main(["film", "--n", "16", "--json"] + argv) == 0
        outs.append(json.loads(capsys.readouterr().out))
    assert outs[0]["inputs"]["e_um"] == [-19.0, 19.0, 0.0]
    assert outs[0]["force_N"] == outs[1]["force_N"]


_SECTIONS = ["grid", "geometry", "fluid", "run", "integrator", "dynamics", "gait", "contact", "", "grdi"]
_KEYS = ["n_theta", "c_m", "mu_Pas", "cycles", "t_start_s", "rupture_hmin_m", "head_mass_kg", "body_weight_N",
         "sigma_m", "", "x"]
_VALUES = st.one_of(st.sampled_from(["nan", "inf", "-inf", "1e30", "-1", "0", "true", '""', "[1,2]", "abc",
                                     "1e-30", "100000000000000000000", "{a=1}"]),
                    st.floats(allow_nan=False).map(repr), st.integers(-10**25, 10**25).map(str))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.sampled_from(_SECTIONS), st.sampled_from(_KEYS), _VALUES), min_size=1, max_size=3))
def test_junk_overrides_exit_2_with_a_field_or_are_valid(tmp_path, monkeypatch, overrides):
    """Any mix of junk --set overrides: the config either loads or fails with ConfigError
    naming a field and a fix; never another exception."""
    from hipmj.config import load_config
    from hipmj.errors import ConfigError
    sets = tuple(f"{s}.{k}={v}" if s or k else f"{s}{k}={v}" for s, k, v in overrides)
    try:
        load_config(None, "default", sets)
    except ConfigError as ex:
        assert ex.field and ex.problem, ex
        assert ex.fix, ex


def test_resume_flags_are_refused_not_ignored(tmp_path, capsys):
    for extra, flag in ((["--set", "grid.n_theta=32"], "--set"), (["--out", "x"], "--out"), (["--force"], "--force")):
        rc = main(["run", "--resume", str(tmp_path), "--no-progress"] + extra)
        err = capsys.readouterr().err
        assert rc == 2 and err.startswith(f"hipmj: error: {flag}: cannot be combined with --resume"), err


def test_lock_of_a_dead_process_is_stale_and_a_live_one_holds(tmp_path):
    from hipmj.errors import ConfigError
    from hipmj.output.series import LOCK_FILE, acquire_lock, lock_owner, release_lock
    (tmp_path / LOCK_FILE).write_text(json.dumps({"pid": 2 ** 22 + 12345, "host": os.uname().nodename}))
    assert lock_owner(tmp_path) is None                      # dead pid: stale
    acquire_lock(tmp_path)                                   # taken over
    assert json.loads((tmp_path / LOCK_FILE).read_text())["pid"] == os.getpid()
    release_lock(tmp_path)
    assert not (tmp_path / LOCK_FILE).exists()
    (tmp_path / LOCK_FILE).write_text(json.dumps({"pid": os.getppid(), "host": os.uname().nodename}))
    assert lock_owner(tmp_path) == os.getppid()              # a live process (our parent)
    with pytest.raises(ConfigError, match=r"held by a running hipmj process"):
        acquire_lock(tmp_path)


TINY_CFG = ("grid.n_theta=16", "grid.n_phi=16", "output.rerun=false")


def test_a_ruptured_run_is_not_resumable_and_reports_the_time_with_digits(tmp_path):
    """rupture_hmin_m = 20 um (above the ~0.5 um equilibrium film of this 16 x 16 grid, below
    c = 30 um): the run ruptures at its first step; summary: ruptured, resumable false, no
    checkpoint kept, the rupture time printed with sub-millisecond digits."""
    from hipmj.config import load_config
    from hipmj.runs import run_to_folder
    cfg = load_config(None, "default", TINY_CFG + ("output.plots=false", "integrator.rupture_hmin_m=20e-6"))
    s = run_to_folder(cfg, tmp_path / "r", progress=False, t_end_s=0.01)
    assert s["status"] == "ruptured" and s["resumable"] is False, s
    assert "t = 0 s" in s["message"] or "t = 0." in s["message"], s["message"]
    assert not (tmp_path / "r" / "checkpoint.npz").exists()
    assert not (tmp_path / "r" / ".hipmj.lock").exists()
    back = json.loads((tmp_path / "r" / "summary.json").read_text(), parse_constant=lambda c: 1 / 0)
    assert back["status"] == "ruptured" and back["resumable"] is False


def test_disk_full_while_plotting_is_output_failed_not_completed(tmp_path, monkeypatch):
    import errno

    from matplotlib.figure import Figure

    from hipmj.config import load_config
    from hipmj.runs import run_to_folder

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(Figure, "savefig", full)
    cfg = load_config(None, "default", TINY_CFG)
    s = run_to_folder(cfg, tmp_path / "r", progress=False, t_end_s=0.003)
    on_disk = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["status"] == on_disk["status"] == "output-failed", s
    assert "No space left" in on_disk["message"] and "fix:" in on_disk["message"]
    assert on_disk["steps"] > 0                       # what the run computed is kept


@pytest.mark.parametrize("command", ["run", "compare"])
def test_setup_error_leaves_no_folder_and_names_the_gait_file(tmp_path, monkeypatch, capsys, command):
    """An OrthoLoad file without angle columns: the head does not rotate, no steady film
    exists for initial.mode = 'equilibrium'; exit 2 naming gait.file and a fix, no folder.
    compare checks the elastic massless start without its steady solve
    (simulate.check_start), and rejects it all the same."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "o.txt").write_text("Time\tFx\tFy\tFz\n" + "".join(f"{k * 0.1:.1f}\t30\t-5\t-250\n" for k in range(11)))
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rc = main([command, "--out", "out", "--no-progress", "--set", 'gait.file="o.txt"',
                   "--set", 'gait.format="orthoload"', "--set", "grid.n_theta=16", "--set", "grid.n_phi=16"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("hipmj: error: gait.file: the head does not rotate"), err
    assert "(fix: add Flexion/Abduction/Rotation columns" in err
    assert not (tmp_path / "out").exists()


def test_force_replaces_the_old_folder_only_after_setup(tmp_path, monkeypatch, capsys):
    """--force over a folder whose new run fails in set-up (a zero-load gait file): the old
    folder is untouched; with a good config the old content is gone and the new run's is there."""
    monkeypatch.chdir(tmp_path)
    old = tmp_path / "out"
    old.mkdir()
    (old / "notes.txt").write_text("old run\n")
    (tmp_path / "z.csv").write_text(H.gait_csv(scale=0.0))
    rc = main(["run", "--out", "out", "--force", "--no-progress", "--set", 'gait.file="z.csv"'])
    assert rc == 2 and "gait.file" in capsys.readouterr().err
    assert (old / "notes.txt").read_text() == "old run\n"
    rc = main(["run", "--out", "out", "--force", "--no-progress", "--until", "0.002",
               "--set", "grid.n_theta=16", "--set", "grid.n_phi=16", "--set", "output.rerun=false",
               "--set", "output.plots=false"])
    assert rc == 0, capsys.readouterr().err
    assert not (old / "notes.txt").exists() and (old / "series.csv").exists()
    assert not any(p.name.startswith(".out.") for p in tmp_path.iterdir())    # no temp folders left


def test_percent_bw_table_uses_its_own_body_weight_unless_set(tmp_path):
    """A %BW table with '# body_weight_N: 600': unset gait.body_weight_N scales by the
    header's 600 N (not the 836 N default, which made loads 39 % too high); an explicit
    value wins; a table without the header falls back on 836 N."""
    import numpy as np

    from hipmj.config import load_config
    from hipmj.simulate import Loading
    p = tmp_path / "bw.csv"
    p.write_text(H.gait_csv(scale=0.2, header=("# force_unit: %BW", "# body_weight_N: 600")))
    q = tmp_path / "nobw.csv"
    q.write_text(H.gait_csv(scale=0.2, header=("# force_unit: %BW",)))
    own = Loading(load_config(None, "default", (f'gait.file="{p}"',)))
    told = Loading(load_config(None, "default", (f'gait.file="{p}"', "gait.body_weight_N=836")))
    default = Loading(load_config(None, "default", (f'gait.file="{q}"',)))
    assert own.cycle.body_weight_N == 600.0 and told.cycle.body_weight_N == 836.0
    assert default.cycle.body_weight_N == 836.0
    np.testing.assert_allclose(own.cycle.force_N, told.cycle.force_N * (600.0 / 836.0), rtol=1e-14)
    np.testing.assert_allclose(default.cycle.force_N, told.cycle.force_N, rtol=1e-14)
