"""The CLI on bad input: exit code 2, 'hipmj: error: <field>: ...' on stderr, no
traceback, and no results folder left behind."""
from __future__ import annotations

import pytest

from hipmj.cli import main

COLS = "time_s,fx,fy,fz,flexion_deg,abduction_deg,rotation_deg"

# (TOML text, field named first in the message, fragment)
BAD_TOML = [
    ("[geometry]\nc = 30e-6\n", "geometry.c", "unknown key"),
    ("[geomtry]\nc_m = 30e-6\n", "geomtry", "unknown section"),
    ('[geometry]\nc_m = "30e-6"\n', "geometry.c_m", "positive finite number"),
    ("[geometry]\nc_m = -30e-6\n", "geometry.c_m", "positive"),
    ("[geometry]\nc_m = 0.002\n", "geometry.c_m", "not small against Rc"),
    ("[geometry]\nRc_m = 0\n", "geometry.Rc_m", "positive"),
    ("[fluid]\nmu_Pas = nan\n", "fluid.mu_Pas", "finite"),
    ("[fluid]\nmu_Pas = -inf\n", "fluid.mu_Pas", "finite"),
    ("[dynamics]\nmode = \"inertial\"\nhead_mass_kg = 0\n", "dynamics.head_mass_kg", "positive"),
    ("[dynamics]\nmode = \"quasi\"\n", "dynamics.mode", "unknown dynamics mode"),
    ("[dynamics]\ngravity_anatomical_mps2 = [0, -9.81]\n", "dynamics.gravity_anatomical_mps2", "three"),
    ("[grid]\nn_theta = 64.0\n", "grid.n_theta", "integer"),
    ("[grid]\nn_theta = 4\n", "grid.n_theta", ">= 8"),
    ("[grid]\nbeta_deg = true\n", "grid.beta_deg", "[0, 180)"),
    ("[grid]\nn_theta = 100\nn_phi = 64\n[solver]\nlevels = 4\n", "grid.n_theta", "cannot be coarsened"),
    ("[solver]\ntol = 0\n", "solver.tol", "positive"),
    ("[solver]\nlevels = 0\n", "solver.levels", "integer"),
    ("[solver]\ncavitation = 1\n", "solver.cavitation", "true or false"),
    ("[run]\ncycles = 0\n", "run.cycles", ">= 1"),
    ("[run]\ncycles = 2.5\n", "run.cycles", "integer"),
    ("[film]\nsqueeze = false\n", "film.squeeze", "massless mode needs the squeeze term"),
    ("[film]\nvelocity_model = \"booker\"\n", "film.velocity_model", "unknown velocity model"),
    ("[bearing]\nmaterial = \"rigid\"\n[initial]\nmode = \"given\"\ne_um = [0, 0, 31]\n", "initial.e_um",
     "not inside the clearance"),
    ("[integrator]\nrtol = nan\n", "integrator.rtol", "finite"),
    ("[cup]\ninclination_deg = 120\n", "cup.inclination_deg", "degrees"),
    ("[gait]\nformat = \"c3d\"\n", "gait.format", "unknown format"),
    ("geometry = 3\n", "geometry", "must be a table"),
    ("[geometry\n", "--config", "not valid TOML"),
]


def _check_error(capsys, rc, field, fragment, out_dir=None):
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith(f"hipmj: error: {field}: "), err
    assert fragment in err, err
    assert "Traceback" not in err
    if out_dir is not None:
        assert not out_dir.exists(), f"{out_dir} was created for a rejected input"
    return err


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)          # a default results/ folder would land here
    return tmp_path


@pytest.fixture
def no_work(monkeypatch):
    """A rejected input must never get as far as a run: fail fast instead of simulating."""
    import hipmj.runs as results
    import hipmj.simulate as simulate

    def refuse(*a, **k):
        raise AssertionError("the bad input was not rejected: the run started")
    for mod, name in ((results, "run_to_folder"), (results, "compare"), (simulate, "simulate")):
        monkeypatch.setattr(mod, name, refuse)


@pytest.mark.parametrize("toml, field, fragment", BAD_TOML, ids=[b[1] + ":" + b[2] for b in BAD_TOML])
@pytest.mark.parametrize("command", ["run", "compare", "equilibrium"])
def test_bad_config_file(in_tmp, no_work, capsys, command, toml, field, fragment):
    cfg = in_tmp / "bad.toml"
    cfg.write_text(toml)
    out = in_tmp / "out"
    argv = [command, "--config", str(cfg)] + (["--out", str(out), "--no-progress"] if command != "equilibrium" else [])
    _check_error(capsys, main(argv), field, fragment, out)
    assert not (in_tmp / "results").exists()


@pytest.mark.parametrize("argv, field, fragment", [
    (["--config", "missing.toml"], "--config", "not found"),
    (["--preset", "papr"], "--preset", "unknown preset"),
    (["--set", "grid.n_theta"], "--set", "not section.key=value"),
    (["--set", "grid.n_theta=abc"], "grid.n_theta", "integer"),
    (["--set", "geometry.c_m=nan"], "geometry.c_m", "finite"),
    (["--set", "nosuch.key=1"], "nosuch", "unknown section"),
    (["--velocity-model", "booker"], "film.velocity_model", "unknown velocity model"),
    (["--dynamics", "quasi"], "dynamics.mode", "unknown dynamics mode"),
    (["--initial-state", "rest"], "initial.mode", "unknown initial state"),
    (["--cycles", "-1"], "run.cycles", ">= 1"),
    (["--preset", "paper", "--dynamics", "massless"], "film.squeeze", "squeeze"),
])
def test_bad_run_flags(in_tmp, no_work, capsys, argv, field, fragment):
    out = in_tmp / "out"
    _check_error(capsys, main(["run", "--out", str(out), "--no-progress"] + argv), field, fragment, out)
    assert not (in_tmp / "results").exists()


def test_bad_compare_flags(in_tmp, no_work, capsys):
    out = in_tmp / "cmp"
    _check_error(capsys, main(["compare", "--out", str(out), "--cycles", "-3"]), "run.cycles", ">= 1", out)
    _check_error(capsys, main(["compare", "--out", str(out), "--preset", "nope"]), "--preset", "unknown", out)
    _check_error(capsys, main(["compare", "--out", str(out), "--set", "solver.levels=99"]), "solver.levels",
                 "integer", out)


@pytest.mark.parametrize("command", ["run", "compare"])
def test_cycles_zero_is_rejected(in_tmp, no_work, capsys, command):
    out = in_tmp / "out"
    _check_error(capsys, main([command, "--out", str(out), "--no-progress", "--cycles", "0"]), "run.cycles",
                 ">= 1", out)


@pytest.mark.parametrize("argv, field, fragment", [
    (["--n", "4"], "grid.n_theta", ">= 8"),
    (["--n", "64", "--m", "7"], "grid.n_phi", ">= 8"),
    (["--c=-1e-6"], "geometry.c_m", "positive"),
    (["--c", "0"], "geometry.c_m", "positive"),
    (["--c", "0.01"], "geometry.c_m", "not small against Rc"),
    (["--Rc", "nan"], "geometry.Rc_m", "finite"),
    (["--mu", "0"], "fluid.mu_Pas", "positive"),
    (["--mu", "inf"], "fluid.mu_Pas", "finite"),
    (["--beta", "200"], "grid.beta_deg", "[0, 180)"),
    (["--beta", "nan"], "grid.beta_deg", "[0, 180)"),
    (["--velocity-model", "booker"], "film.velocity_model", "unknown velocity model"),
])
def test_bad_film_arguments(capsys, argv, field, fragment):
    _check_error(capsys, main(["film", "--n", "16"] + argv), field, fragment)


def test_film_head_outside_the_clearance(capsys):
    rc = main(["film", "--n", "16", "--e", "0,40,0", "--set", 'bearing.material="rigid"'])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("hipmj: error: --e: |e| = 40 um is not inside the clearance c = 30 um"), err
    assert "(fix: " in err


@pytest.mark.parametrize("command, argv", [
    ("film", ["--e", "1,2"]),
    ("film", ["--e", "nan,0,0"]),
    ("film", ["--v", "0,0,inf"]),
    ("film", ["--omega", "a,b,c"]),
    ("film", ["--n", "64.5"]),
    ("equilibrium", ["--load", "0,1000"]),
    ("equilibrium", ["--omega", "0,0,nan"]),
    ("equilibrium", ["--frame", "pelvis"]),
    ("run", ["--cycles", "two"]),
    ("run", ["--until", "soon"]),
])
def test_bad_vectors_and_numbers_are_argparse_errors(in_tmp, capsys, command, argv):
    out = in_tmp / "out"
    extra = ["--out", str(out)] if command == "run" else []
    with pytest.raises(SystemExit) as ei:
        main([command] + extra + argv)
    assert ei.value.code == 2
    err = capsys.readouterr().err
    assert "error:" in err and "Traceback" not in err, err
    assert not out.exists()


def test_equilibrium_nonfinite_time(capsys):
    rc = main(["equilibrium", "--time", "nan"])
    err = capsys.readouterr().err
    assert rc == 2 and "finite" in err and "Traceback" not in err, err


# ------------------------------------------------------------------- bad gait files through the CLI
def _gait(tmp_path, kind):
    rows = [f"{k / 10:g},100,0,{1000 + 100 * (k % 10 != 0) * k:g},{k % 10:g},0,0" for k in range(11)]
    header = ["# force_unit: N"]
    cols = COLS
    if kind == "duplicate":
        rows[4] = rows[3]
    elif kind == "nan":
        rows[4] = "0.4,100,0,nan,4,0,0"
    elif kind == "no unit":
        header = []
    elif kind == "missing column":
        cols = COLS.replace(",fy", ",fyy")
    elif kind == "aperiodic":
        rows[-1] = "1,100,0,5000,0,0,0"
    p = tmp_path / f"{kind.replace(' ', '_')}.csv"
    p.write_text("\n".join(header + [cols] + rows) + "\n")
    return p


GAIT_CASES = [("duplicate", "duplicate time"), ("nan", "not finite"), ("no unit", "force unit is not stated"),
              ("missing column", "missing column(s) 'fy'"), ("aperiodic", "not periodic"),
              ("missing file", "gait file not found")]


@pytest.mark.parametrize("kind, fragment", GAIT_CASES, ids=[g[0] for g in GAIT_CASES])
def test_bad_gait_file_equilibrium(in_tmp, capsys, kind, fragment):
    p = in_tmp / "nope.csv" if kind == "missing file" else _gait(in_tmp, kind)
    rc = main(["equilibrium", "--set", f'gait.file="{p}"'])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith(f"hipmj: error: gait.file: {p}: ") and fragment in err, err


@pytest.mark.parametrize("command", ["run", "compare"])
@pytest.mark.parametrize("kind, fragment", GAIT_CASES, ids=[g[0] for g in GAIT_CASES])
def test_bad_gait_file_run_leaves_no_folder(in_tmp, capsys, command, kind, fragment):
    p = in_tmp / "nope.csv" if kind == "missing file" else _gait(in_tmp, kind)
    out = in_tmp / "out"
    serial = ["--serial"] if command == "compare" else []
    rc = main([command, "--out", str(out), "--no-progress", "--set", f'gait.file="{p}"'] + serial)
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith(f"hipmj: error: gait.file: {p}: ") and fragment in err, err
    assert not out.exists()


@pytest.mark.parametrize("until", ["nan", "inf", "-1", "0"])
def test_run_until_must_be_after_start(in_tmp, no_work, capsys, until):
    out = in_tmp / "out"
    rc = main(["run", "--out", str(out), "--no-progress", f"--until={until}",
               "--set", "grid.n_theta=16", "--set", "grid.n_phi=16"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("hipmj: error: --until: "), err
    assert not out.exists()


def test_film_continuation_on_rigid_surfaces(capsys):
    """--method continuation is for elastic surfaces: a ConfigError naming --method and the fix."""
    rc = main(["film", "--n", "16", "--set", 'bearing.material="rigid"', "--method", "continuation"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("hipmj: error: --method: the pseudo-transient continuation is for elastic"), err
    assert "(fix: " in err
