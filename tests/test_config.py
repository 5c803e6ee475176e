"""Config validation: every bad input raises ConfigError naming the field and a fix,
before any work starts; gait tables referenced by a config fail the same way."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from hipmj.config import (PRESETS, GridSpec, RunConfig, SolverOptions, config_from_dict,
                          load_config, parse_override)
from hipmj.errors import ConfigError, GaitDataError, HipmjError

NAN, INF = float("nan"), float("inf")

# (config dict, field the message must start with, a fragment of the message)
BAD_CONFIGS = [
    # unknown sections and keys
    ({"geomtry": {"c_m": 30e-6}}, "geomtry", "unknown section"),
    ({"geometry": {"c": 30e-6}}, "geometry.c", "unknown key"),
    ({"geometry": 5}, "geometry", "must be a table"),
    ({"geometry": [1, 2]}, "geometry", "must be a table"),
    # wrong types
    ({"geometry": {"c_m": "30e-6"}}, "geometry.c_m", "positive finite number"),
    ({"geometry": {"Rc_m": True}}, "geometry.Rc_m", "positive finite number"),
    ({"fluid": {"mu_Pas": [0.5]}}, "fluid.mu_Pas", "positive finite number"),
    ({"grid": {"n_theta": 64.0}}, "grid.n_theta", "integer"),
    ({"grid": {"n_phi": "64"}}, "grid.n_phi", "integer"),
    ({"grid": {"n_theta": True}}, "grid.n_theta", "integer"),
    ({"grid": {"beta_deg": True}}, "grid.beta_deg", "[0, 180)"),
    ({"grid": {"beta_deg": "45"}}, "grid.beta_deg", "[0, 180)"),
    ({"solver": {"levels": 3.0}}, "solver.levels", "integer"),
    ({"solver": {"levels": True}}, "solver.levels", "integer"),
    ({"solver": {"pre_sweeps": False}}, "solver.pre_sweeps", "integer"),
    ({"solver": {"max_cycles": 60.5}}, "solver.max_cycles", "integer"),
    ({"solver": {"cavitation": "yes"}}, "solver.cavitation", "true or false"),
    ({"solver": {"full_multigrid": 1}}, "solver.full_multigrid", "true or false"),
    ({"solver": {"cycle": ["V"]}}, "solver.cycle", "'V' or 'W'"),
    ({"run": {"cycles": 4.0}}, "run.cycles", "integer"),
    ({"run": {"cycles": True}}, "run.cycles", "integer"),
    ({"film": {"squeeze": 1}}, "film.squeeze", "true or false"),
    ({"film": {"velocity_model": 3}}, "film.velocity_model", "string"),
    ({"gait": {"file": 3}}, "gait.file", "string"),
    ({"gait": {"allow_aperiodic": "no"}}, "gait.allow_aperiodic", "true or false"),
    ({"output": {"rerun": "no"}}, "output.rerun", "true or false"),
    ({"output": {"plots": 0}}, "output.plots", "true or false"),
    ({"integrator": {"rtol": True}}, "integrator.rtol", "finite number"),
    ({"integrator": {"h_max_s": "2e-3"}}, "integrator.h_max_s", "positive"),
    ({"cup": {"inclination_deg": "45"}}, "cup.inclination_deg", "degrees"),
    # vectors
    ({"initial": {"mode": "given", "e_um": [1.0, 2.0]}}, "initial.e_um", "three"),
    ({"initial": {"e_um": [1.0, 2.0, 3.0, 4.0]}}, "initial.e_um", "three"),
    ({"initial": {"v_mps": "0,0,0"}}, "initial.v_mps", "list of three numbers"),
    ({"initial": {"v_mps": [True, 0, 0]}}, "initial.v_mps", "list of three numbers"),
    ({"dynamics": {"gravity_anatomical_mps2": "123"}}, "dynamics.gravity_anatomical_mps2", "list of three"),
    ({"dynamics": {"gravity_anatomical_mps2": 9.81}}, "dynamics.gravity_anatomical_mps2", "list of three"),
    ({"dynamics": {"gravity_anatomical_mps2": [0, 0, "g"]}}, "dynamics.gravity_anatomical_mps2", "list of three"),
    # non-physical values
    ({"geometry": {"c_m": 0.0}}, "geometry.c_m", "positive"),
    ({"geometry": {"c_m": -30e-6}}, "geometry.c_m", "positive"),
    ({"geometry": {"Rc_m": 0.0}}, "geometry.Rc_m", "positive"),
    ({"geometry": {"Rc_m": -0.014}}, "geometry.Rc_m", "positive"),
    ({"geometry": {"c_m": 0.002}}, "geometry.c_m", "not small against Rc"),
    ({"geometry": {"c_m": 0.01}}, "geometry.c_m", "not small against Rc"),
    ({"geometry": {"c_m": 1e-310}}, "geometry.c_m", "below 1 nm"),
    ({"geometry": {"Rc_m": 14.0}}, "geometry.Rc_m", "over 1 m"),
    ({"fluid": {"mu_Pas": 1e-300}}, "fluid.mu_Pas", "outside"),
    ({"fluid": {"mu_Pas": 1e300}}, "fluid.mu_Pas", "outside"),
    ({"fluid": {"mu_Pas": 0.0}}, "fluid.mu_Pas", "positive"),
    ({"fluid": {"mu_Pas": -0.5}}, "fluid.mu_Pas", "positive"),
    ({"dynamics": {"mode": "inertial", "head_mass_kg": 0.0}}, "dynamics.head_mass_kg", "positive"),
    ({"dynamics": {"head_mass_kg": -0.1}}, "dynamics.head_mass_kg", "positive"),
    ({"gait": {"body_weight_N": 0}}, "gait.body_weight_N", "positive"),
    ({"grid": {"n_theta": 4}}, "grid.n_theta", ">= 8"),
    ({"grid": {"n_phi": 0}}, "grid.n_phi", ">= 8"),
    ({"grid": {"n_theta": 10 ** 6}}, "grid.n_theta", "memory"),
    ({"grid": {"beta_deg": 180.0}}, "grid.beta_deg", "[0, 180)"),
    ({"grid": {"beta_deg": -1.0}}, "grid.beta_deg", "[0, 180)"),
    ({"solver": {"levels": 0}}, "solver.levels", "integer"),
    ({"solver": {"levels": 10 ** 9}}, "solver.levels", "integer"),
    ({"solver": {"max_cycles": 0}}, "solver.max_cycles", "integer"),
    ({"solver": {"max_cycles": 10 ** 12}}, "solver.max_cycles", "integer"),
    ({"solver": {"coarsest": 0}}, "solver.coarsest", "integer"),
    ({"solver": {"pre_sweeps": 0, "post_sweeps": 0}}, "solver.pre_sweeps", ">= 1"),
    ({"solver": {"pre_sweeps": -1}}, "solver.pre_sweeps", "integer"),
    ({"solver": {"tol": 0.0}}, "solver.tol", "positive"),
    ({"solver": {"tol": -1e-8}}, "solver.tol", "positive"),
    # grid not coarsenable for the chosen multigrid depth (caught before the solver is built)
    ({"solver": {"levels": 3}, "grid": {"n_theta": 66, "n_phi": 64}}, "grid.n_theta", "cannot be coarsened"),
    ({"solver": {"levels": 8}, "grid": {"n_theta": 64, "n_phi": 64}}, "grid.n_theta", "cannot be coarsened"),
    ({"solver": {"levels": 4}, "grid": {"n_theta": 64, "n_phi": 60}}, "grid.n_phi", "cannot be coarsened"),
    ({"run": {"cycles": 0}}, "run.cycles", ">= 1"),
    ({"run": {"cycles": -2}}, "run.cycles", ">= 1"),
    ({"run": {"t_start_s": -1.0}}, "run.t_start_s", ">= 0"),
    ({"run": {"duration_s": -1.0}}, "run.duration_s", ">= 0"),
    ({"bearing": {"material": "rigid"}, "initial": {"mode": "given", "e_um": [0.0, 0.0, 30.0]}}, "initial.e_um",
     "not inside the clearance"),
    ({"bearing": {"material": "rigid"}, "initial": {"mode": "given", "e_um": [25.0, 25.0, 0.0]}}, "initial.e_um",
     "not inside the clearance"),
    ({"integrator": {"atol_position_m": 0.0}}, "integrator.atol_position_m", "positive"),
    ({"integrator": {"atol_velocity_mps": -1.0}}, "integrator.atol_velocity_mps", "positive"),
    ({"integrator": {"balance_rtol": 0.0}}, "integrator.balance_rtol", "positive"),
    ({"integrator": {"rtol": -1e-6}}, "integrator.rtol", ">= 0"),
    ({"integrator": {"step_cap": -0.5}}, "integrator.step_cap", ">= 0"),
    ({"integrator": {"h_initial_s": 1e-1}}, "integrator.h_initial_s", "h_min_s <= h_initial_s <= h_max_s"),
    ({"output": {"field_interval_s": 0.0}}, "output.field_interval_s", "positive"),
    ({"cup": {"inclination_deg": 95.0}}, "cup.inclination_deg", "degrees"),
    ({"cup": {"anteversion_deg": -60.0}}, "cup.anteversion_deg", "degrees"),
    # NaN / inf anywhere (NaN fails every comparison, so each check must test finiteness)
    ({"geometry": {"c_m": NAN}}, "geometry.c_m", "finite"),
    ({"geometry": {"Rc_m": INF}}, "geometry.Rc_m", "finite"),
    ({"geometry": {"Rc_m": 10 ** 400}}, "geometry.Rc_m", "finite"),
    ({"fluid": {"mu_Pas": NAN}}, "fluid.mu_Pas", "finite"),
    ({"grid": {"beta_deg": NAN}}, "grid.beta_deg", "[0, 180)"),
    ({"solver": {"tol": NAN}}, "solver.tol", "finite"),
    ({"solver": {"tol": INF}}, "solver.tol", "finite"),
    ({"dynamics": {"head_mass_kg": NAN}}, "dynamics.head_mass_kg", "finite"),
    ({"dynamics": {"gravity_anatomical_mps2": [0, 0, NAN]}}, "dynamics.gravity_anatomical_mps2", "finite"),
    ({"dynamics": {"gravity_anatomical_mps2": [0, 0, 10 ** 400]}}, "dynamics.gravity_anatomical_mps2", "finite"),
    ({"integrator": {"rtol": NAN}}, "integrator.rtol", "finite"),
    ({"integrator": {"step_cap": NAN}}, "integrator.step_cap", "finite"),
    ({"integrator": {"step_cap": INF}}, "integrator.step_cap", "finite"),
    ({"integrator": {"h_max_s": INF}}, "integrator.h_max_s", "finite"),
    ({"integrator": {"rupture_hmin_m": NAN}}, "integrator.rupture_hmin_m", "finite"),
    ({"gait": {"body_weight_N": INF}}, "gait.body_weight_N", "finite"),
    ({"cup": {"inclination_deg": NAN}}, "cup.inclination_deg", "degrees"),
    ({"cup": {"anteversion_deg": INF}}, "cup.anteversion_deg", "degrees"),
    ({"initial": {"e_um": [NAN, 0, 0]}}, "initial.e_um", "finite"),
    ({"initial": {"v_mps": [0, INF, 0]}}, "initial.v_mps", "finite"),
    ({"run": {"t_start_s": NAN}}, "run.t_start_s", "finite"),
    ({"run": {"duration_s": INF}}, "run.duration_s", "finite"),
    ({"output": {"field_interval_s": NAN}}, "output.field_interval_s", "finite"),
    # unknown names
    ({"film": {"velocity_model": "booker"}}, "film.velocity_model", "unknown velocity model"),
    ({"dynamics": {"mode": "quasi-static"}}, "dynamics.mode", "unknown dynamics mode"),
    ({"dynamics": {"mode": ["massless"]}}, "dynamics.mode", "unknown dynamics mode"),
    ({"initial": {"mode": "rest"}}, "initial.mode", "unknown initial state"),
    ({"initial": {"frame": "pelvis"}}, "initial.frame", "unknown frame"),
    ({"integrator": {"rule": "rk4"}}, "integrator.rule", "unknown rule"),
    ({"gait": {"format": "c3d"}}, "gait.format", "unknown format"),
    ({"solver": {"smoother": "jacobi"}}, "solver.smoother", "must be 'line'"),
    ({"solver": {"cycle": "F"}}, "solver.cycle", "'V' or 'W'"),
    # inconsistent combinations
    ({"film": {"squeeze": False}}, "film.squeeze", "massless mode needs the squeeze term"),
    ({"film": {"squeeze": False}, "dynamics": {"mode": "massless"}}, "film.squeeze", "squeeze"),
    # bearing materials
    ({"bearing": {"material": "metal"}}, "bearing.material", "unknown bearing material"),
    ({"bearing": {"deformation": "fe"}}, "bearing.deformation", "unknown deformation model"),
    ({"bearing": {"material": "custom", "head_E_Pa": -1e9, "head_nu": 0.3, "cup_E_Pa": 1e9, "cup_nu": 0.3}},
     "bearing.head_E_Pa", "finite number in [1e+06, 2e+12]"),
    ({"bearing": {"material": "mom", "cup_E_Pa": 230}}, "bearing.cup_E_Pa", "2e+12"),  # GPa given as Pa
    ({"bearing": {"material": "mom", "head_nu": 0.5}}, "bearing.head_nu", "[0, 0.5)"),
    ({"bearing": {"material": "mom", "cup_nu": -0.1}}, "bearing.cup_nu", "[0, 0.5)"),
    ({"bearing": {"material": "rigid", "head_E_Pa": 230e9}}, "bearing.head_E_Pa", "no elastic data"),
    ({"bearing": {"material": "custom", "head_E_Pa": 230e9, "head_nu": 0.3}}, "bearing.cup_E_Pa", "needs it"),
    ({"bearing": {"material": "mom", "liner_thickness_m": 8e-3}}, "bearing.liner_E_Pa", "needs its thickness"),
    ({"bearing": {"material": "mop", "liner_thickness_m": 20e-6}}, "bearing.liner_thickness_m", "clearance"),
    ({"bearing": {"material": "mop", "liner_thickness_m": 0.02}}, "bearing.liner_thickness_m", "cup radius"),
    ({"bearing": {"material": "mom", "head_Rq_m": 30e-6}}, "bearing.head_Rq_m", "not below the clearance"),
    ({"bearing": {"material": "mom", "cup_Rq_m": -1e-9}}, "bearing.cup_Rq_m", ">= 0"),
    ({"bearing": {"material": "rigid", "deformation": "half-space"}}, "bearing.deformation", "needs elastic surfaces"),
    ({"bearing": {"material": "coc", "deformation": "constrained-column"}}, "bearing.deformation", "needs a liner"),
]


def _ids(case):
    d, field, _ = case
    return f"{field}:{str(d)[:40]}"


@pytest.mark.parametrize("d, field, fragment", BAD_CONFIGS, ids=[_ids(c) for c in BAD_CONFIGS])
def test_bad_config_raises_config_error_naming_field_and_fix(d, field, fragment):
    with pytest.raises(ConfigError) as ei:
        config_from_dict(d)
    ex = ei.value
    msg = str(ex)
    assert ex.field == field, msg
    assert msg.startswith(f"{field}: "), msg
    assert fragment in msg, msg
    assert "(fix: " in msg and ex.fix, f"no fix given: {msg}"


def _typed_fields():
    from dataclasses import fields
    from hipmj.config import SECTION_CLASSES
    bad = {"bool": ["yes", 1, None], "float": [NAN, INF, "1", True, None, [1.0]], "str": [3, None, ["x"]],
           "int": [1.5, True, "8", None], "int | None": [1.5, True, "8"],
           "float | None": [NAN, INF, "1", True, [1.0]], "tuple": ["1,2,3", [1, 2], [NAN, 0, 0]]}
    for sec, cls in sorted(SECTION_CLASSES.items()):
        for f in fields(cls):
            if f.init:
                for v in bad.get(f.type, []):
                    yield sec, f.name, v


@pytest.mark.parametrize("sec, key, value", list(_typed_fields()))
def test_every_field_rejects_the_wrong_type(sec, key, value):
    """Each field (also ones added later) rejects values of the wrong type or NaN/inf."""
    with pytest.raises(ConfigError) as ei:
        config_from_dict({sec: {key: value}})
    assert ei.value.field == f"{sec}.{key}" and ei.value.fix, str(ei.value)


def test_config_root_must_be_a_table():
    with pytest.raises(ConfigError, match=r"^config: must be a table"):
        config_from_dict([("geometry", {})])


def test_valid_configs_still_build():
    assert config_from_dict({}) == RunConfig()
    cfg = config_from_dict({"geometry": {"Rc_m": 0.014, "c_m": 3e-5}, "fluid": {"mu_Pas": 1},  # int for float is fine
                            "grid": {"n_theta": 64, "n_phi": 32, "beta_deg": 0},
                            "solver": {"levels": 3, "tol": 1e-6, "cavitation": False},
                            "dynamics": {"mode": "inertial", "gravity_anatomical_mps2": [0, 0, -9.81]},
                            "film": {"squeeze": False, "velocity_model": "modified"},
                            "initial": {"mode": "given", "e_um": [1, 2, 3]},
                            "integrator": {"rtol": 0, "step_cap": 0}, "run": {"cycles": 1}})
    assert cfg.fluid.mu_Pas == 1.0 and isinstance(cfg.fluid.mu_Pas, float)
    assert cfg.initial.e_um == (1.0, 2.0, 3.0)
    assert cfg.grid.n_phi == 32 and cfg.solver.levels == 3
    # the multigrid check accepts exactly the grids CupGrid accepts
    from hipmj.grid import CupGrid
    for n, lv in ((64, 6), (64, 5), (96, 6), (48, 4), (40, 4), (8, 3)):
        try:
            CupGrid(n, n, 0.7, lv)
            ok = True
        except ConfigError:
            ok = False
        if ok:
            config_from_dict({"grid": {"n_theta": n, "n_phi": n}, "solver": {"levels": lv}})
        else:
            with pytest.raises(ConfigError, match=r"^grid\.n_theta: .*cannot be coarsened"):
                config_from_dict({"grid": {"n_theta": n, "n_phi": n}, "solver": {"levels": lv}})


def test_direct_dataclass_construction_is_validated_too():
    with pytest.raises(ConfigError, match=r"^solver\.levels"):
        SolverOptions(levels=True)
    with pytest.raises(ConfigError, match=r"^grid\.n_theta"):
        RunConfig(grid=GridSpec(100, 64), solver=SolverOptions(levels=4))
    with pytest.raises(ConfigError, match=r"^grid: must be a GridSpec"):
        RunConfig(grid={"n_theta": 64})


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_build_and_round_trip(name, tmp_path):
    cfg = load_config(None, name)
    p = tmp_path / "c.toml"
    p.write_text(cfg.to_toml())
    assert load_config(str(p)) == cfg


def test_unknown_preset():
    with pytest.raises(ConfigError, match=r"^--preset: unknown preset 'papr'.*fix: choose one of"):
        load_config(None, "papr")


def test_toml_file_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"^--config: file .* not found"):
        load_config(str(tmp_path / "missing.toml"))
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry\nc_m = 3e-5\n")
    with pytest.raises(ConfigError, match=r"^--config: .*not valid TOML"):
        load_config(str(bad))
    with pytest.raises(ConfigError, match=r"^--config: cannot read"):
        load_config(str(tmp_path))                       # a directory
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"a = \"\xff\xfe\"\n")
    with pytest.raises(ConfigError, match=r"^--config: "):
        load_config(str(binary))
    scalar = tmp_path / "scalar.toml"
    scalar.write_text("geometry = 5\n")
    with pytest.raises(ConfigError, match=r"^geometry: must be a table"):
        load_config(str(scalar))
    f = tmp_path / "f.toml"
    f.write_text("[grid]\nn_theta = 64.0\n")
    with pytest.raises(ConfigError, match=r"^grid\.n_theta: must be an integer"):
        load_config(str(f))


def test_overrides():
    assert load_config(None, overrides=("grid.n_theta=64",)).grid.n_theta == 64
    assert load_config(None, overrides=("film.velocity_model=modified",)).film.velocity_model == "modified"
    assert parse_override("gait.file=my gait.csv") == ("gait", "file", "my gait.csv")
    for text, field in (("grid.n_theta", "--set"), ("n_theta=64", "--set"), ("grid.n_theta=abc", "grid.n_theta"),
                        ("grid.n_theta=64.0", "grid.n_theta"), ("geometry.c_m=nan", "geometry.c_m"),
                        ("geometry.c_m=-inf", "geometry.c_m"), ("nosuch.key=1", "nosuch"),
                        ("grid.nope=1", "grid.nope"), ("solver.cavitation=1", "solver.cavitation"),
                        ("initial.e_um=[1, 2]", "initial.e_um"), ("run.cycles=true", "run.cycles")):
        with pytest.raises(ConfigError) as ei:
            load_config(None, overrides=(text,))
        assert ei.value.field == field, str(ei.value)


# --------------------------------------------------------------------------- gait files via a config
COLS = "time_s,fx,fy,fz,flexion_deg,abduction_deg,rotation_deg"


def _table(n=21, period=1.0, aperiodic=0.0, scale=1.0, rate=1.0):
    t = np.linspace(0.0, period, n)
    s = t / period
    rows = []
    for k, tk in enumerate(t):
        ph = 2 * np.pi * s[k]
        fz = scale * (1000.0 + 800.0 * np.sin(ph)) + (aperiodic if k == n - 1 else 0.0)
        rows.append(f"{tk:.9g},{scale * 300 * np.cos(ph):.9g},{scale * 50 * np.sin(ph):.9g},{fz:.9g},"
                    f"{rate * 20 * np.sin(ph):.9g},{rate * 5 * np.cos(ph) - 5 * rate:.9g},{rate * 3 * np.sin(ph):.9g}")
    return rows


def _write(tmp_path, rows, header=("# force_unit: N",), cols=COLS, name="gait.csv"):
    p = tmp_path / name
    p.write_text("\n".join(list(header) + [cols] + list(rows)) + "\n")
    return p


def _loading(path, **gait):
    from hipmj.simulate import Loading
    cfg = load_config(None, overrides=tuple(f"gait.{k}={v}" for k, v in {"file": f'"{path}"', **gait}.items()))
    return Loading(cfg)


def test_good_gait_file_via_config(tmp_path):
    L = _loading(_write(tmp_path, _table()))
    assert L.period_s == pytest.approx(1.0)
    assert np.all(np.isfinite(L.load(0.3)))


BAD_GAIT = [
    ("missing column", dict(cols=COLS.replace(",fz", ",fzz")), GaitDataError, r"missing column\(s\) 'fz'"),
    ("no header", dict(cols=None), GaitDataError, r"missing column\(s\)"),
    ("units not stated", dict(header=("# source: somewhere",)), GaitDataError, r"force unit is not stated"),
    ("unit unknown", dict(header=("# force_unit: kN",)), GaitDataError, r"force_unit 'kN' is not understood"),
    ("time unit", dict(header=("# force_unit: N", "# time_unit: ms")), GaitDataError, r"time_unit 'ms' is not supported"),
    ("angle unit", dict(header=("# force_unit: N", "# angle_unit: rad")), GaitDataError, r"angle_unit 'rad' is not supported"),
    ("duplicate time", dict(rows="dup"), GaitDataError, r"duplicate time"),
    ("non-monotonic", dict(rows="swap"), GaitDataError, r"decreasing \(non-monotonic\)"),
    ("nan", dict(rows="nan"), GaitDataError, r"column 'fz'.*not finite"),
    ("inf", dict(rows="inf"), GaitDataError, r"column 'flexion_deg'.*not finite"),
    ("text", dict(rows="text"), GaitDataError, r"column 'fx'.*'abc' is not a number"),
    ("short row", dict(rows="short"), GaitDataError, r"fields, the header has 7"),
    ("too few rows", dict(rows="few"), GaitDataError, r"only 3 data rows"),
    ("aperiodic", dict(rows="aperiodic"), GaitDataError, r"not periodic.*allow_aperiodic"),
    ("overflow", dict(rows="overflow"), GaitDataError, r"too large to represent"),
    ("huge times", dict(rows="hugetime"), GaitDataError, r"too large or too closely spaced"),
    ("period too short", dict(rows="shortperiod"), GaitDataError, r"the cycle lasts 1e-09 s, outside"),
    ("period too long", dict(rows="longperiod"), GaitDataError, r"the cycle lasts 1e\+06 s, outside"),
    ("%BW, overflowing body weight", dict(header=("# force_unit: %BW",), bw="1e308"), GaitDataError,
     r"too large to represent"),
    ("NUL byte", dict(rows="nul"), GaitDataError, r"line \d+"),
]


def _bad_rows(kind):
    rows = _table()
    if kind == "dup":
        rows[5] = rows[4]
    elif kind == "swap":
        rows[5], rows[6] = rows[6], rows[5]
    elif kind == "nan":
        f = rows[3].split(","); f[3] = "nan"; rows[3] = ",".join(f)
    elif kind == "inf":
        f = rows[3].split(","); f[4] = "inf"; rows[3] = ",".join(f)
    elif kind == "text":
        f = rows[3].split(","); f[1] = "abc"; rows[3] = ",".join(f)
    elif kind == "short":
        rows[3] = ",".join(rows[3].split(",")[:5])
    elif kind == "few":
        rows = rows[:3]
    elif kind == "aperiodic":
        rows = _table(aperiodic=500.0)
    elif kind == "overflow":
        rows = [",".join(["%g" % (k * 0.1)] + ["1e308", "1e308", "1e308"] + ["0", "0", "0"]) for k in range(11)]
        rows[-1] = rows[-1].replace("1e308", "-1e308")
    elif kind == "hugetime":
        rows = [",".join(["%g" % x, "0", "0", "1000", "0", "0", "0"]) for x in (-1e308, -1e307, 1e307, 1e308)]
    elif kind in ("shortperiod", "longperiod"):
        rows = _table(period=1e-9 if kind == "shortperiod" else 1e6)
    elif kind == "nul":
        rows[2] = rows[2] + "\x00"
    return rows


@pytest.mark.parametrize("name, kw, exc, pattern", BAD_GAIT, ids=[b[0] for b in BAD_GAIT])
def test_bad_gait_file_via_config_and_loading(tmp_path, name, kw, exc, pattern):
    kw = dict(kw)
    rows = _bad_rows(kw.pop("rows", None))
    bw = kw.pop("bw", None)
    cols = kw.pop("cols", COLS)
    header = kw.pop("header", ("# force_unit: N",))
    p = tmp_path / "g.csv"
    p.write_text("\n".join(list(header) + ([cols] if cols else []) + rows) + "\n")
    gait = {"body_weight_N": bw} if bw else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(exc, match=pattern) as ei:
            _loading(p, **gait)
    assert str(p) in str(ei.value) and "fix" in str(ei.value).lower(), str(ei.value)


def test_missing_gait_file(tmp_path):
    with pytest.raises(GaitDataError, match=r"gait file not found \(fix: check the path"):
        _loading(tmp_path / "nope.csv")


def test_aperiodic_allowed_blends_the_seam(tmp_path):
    p = _write(tmp_path, _table(aperiodic=500.0))
    L = _loading(p, allow_aperiodic="true")
    c = L.cycle
    np.testing.assert_array_equal(c.force_N[-1], c.force_N[0])
    np.testing.assert_allclose(L.gait.force(0.0), L.gait.force(c.period_s), atol=1e-9)


def test_absurd_magnitudes_warn(tmp_path):
    with pytest.warns(UserWarning, match=r"reach .* N .*check the force unit"):
        _loading(_write(tmp_path, _table(scale=8.0), name="big.csv"))   # 14.7 kN: a warning (20 kN+: an error)
    with pytest.warns(UserWarning, match=r"rad/s .*check that angles are in degrees"):
        _loading(_write(tmp_path, _table(rate=60.0), name="fast.csv"))


def test_percent_bw_table_needs_no_extra_input_with_config_default(tmp_path):
    # the config always supplies gait.body_weight_N (default 836 N)
    L = _loading(_write(tmp_path, _table(scale=0.1), header=("# force_unit: %BW",)))
    assert L.cycle.body_weight_N == 836.0


def test_gait_time_must_be_finite():
    from hipmj.simulate import Loading
    L = Loading(RunConfig())
    with pytest.raises(HipmjError, match=r"finite"):
        L.load(NAN)
    with pytest.raises(ValueError):          # still a ValueError for older callers
        L.gait.force(INF)


def test_orthoload_bad_inputs(tmp_path):
    from hipmj.gait import load_orthoload
    p = tmp_path / "o.txt"
    p.write_text("Time\tFx\tFy\tMx\n0\t1\t2\t3\n0.1\t1\t2\t3\n0.2\t1\t2\t3\n0.3\t1\t2\t3\n")
    with pytest.raises(GaitDataError, match=r"missing column\(s\) fz"):
        load_orthoload(p, 836.0)
    for bw in (0.0, -1.0, NAN, "heavy", True, 10 ** 400):
        with pytest.raises(ConfigError, match=r"^gait\.body_weight_N: "):
            load_orthoload(p, bw)


# --------------------------------------------------------------------------- MJCF model
@pytest.fixture(scope="module")
def mjcf():
    from hipmj.model import DEFAULT_MODEL_PATH
    return DEFAULT_MODEL_PATH.read_text()


def _no_head_joints(xml):
    import re
    return re.sub(r'\s*<joint name="head_[^"]*"[^>]*/>', "", xml)


@pytest.mark.parametrize("edit, pattern", [
    (lambda x: x.replace('<body name="cup"', '<body name="shell"'), r"no body named 'cup'"),
    (lambda x: x.replace('<body name="head"', '<body name="ball"'), r"no body named 'head'"),
    (_no_head_joints, r"no joint named 'head_x'"),
    (lambda x: x.replace('name="head_x" type="slide"', 'name="head_x" type="hinge"'), r"'head_x' must be a slide"),
    (lambda x: x.replace('name="head_rotation" type="ball"', 'name="head_rotation" type="slide" axis="1 1 0"'),
     r"'head_rotation' must be a ball"),
    (lambda x: x.replace('mass="0.1"', 'mass="0"'), r"mass"),
    (lambda x: x.replace('mass="0.1"', 'mass="-0.1"'), r"mass|compile"),
    (lambda x: x.replace('<inertial pos="0 0 0"', '<inertial pos="0.001 0 0"'), r"centre of mass"),
    (lambda x: x.replace("<worldbody>", "<worldbody><bogus/>"), r"cannot compile"),
], ids=["no cup", "no head", "head without joints", "slide is a hinge", "ball is a slide", "mass 0",
        "mass < 0", "offset com", "bad xml"])
def test_bad_mjcf_raises_model_error(mjcf, edit, pattern):
    from hipmj.errors import ModelError
    from hipmj.model import load_model_from_string
    bad = edit(mjcf)
    assert bad != mjcf
    with pytest.raises(ModelError, match=pattern) as ei:
        load_model_from_string(bad)
    assert "fix" in str(ei.value)


@pytest.mark.parametrize("kw, field", [
    ({"head_mass_kg": 0.0}, "head_mass_kg"), ({"head_mass_kg": -0.1}, "head_mass_kg"),
    ({"head_mass_kg": NAN}, "head_mass_kg"), ({"head_mass_kg": "heavy"}, "head_mass_kg"),
    ({"head_mass_kg": True}, "head_mass_kg"), ({"head_mass_kg": [0.1]}, "head_mass_kg"),
    ({"gravity_grid": [0, -9.81]}, "gravity_grid"), ({"gravity_grid": [0, 0, NAN]}, "gravity_grid"),
    ({"gravity_grid": "down"}, "gravity_grid"), ({"gravity_grid": [0, 0, "g"]}, "gravity_grid"),
])
def test_bad_model_arguments(kw, field):
    from hipmj.model import load_model
    with pytest.raises(ConfigError) as ei:
        load_model(**kw)
    assert ei.value.field == field and ei.value.fix, str(ei.value)


def test_model_from_non_string():
    from hipmj.model import load_model_from_string
    with pytest.raises(ConfigError, match=r"^xml: "):
        load_model_from_string(b"<mujoco/>")


def test_bearing_named_pairs_auto_model_and_overrides():
    """Named pairs resolve to their values; E* by Johnson's 1/E* = sum (1 - nu^2)/E; the
    default is CoCrMo on CoCrMo, the paper presets stay rigid; --set picks a pair; a value
    given overrides the pair's."""
    d = load_config(None, "default").bearing
    assert d.material == "mom" and d.deformation_model == "half-space"
    for name in ("paper", "paper-literal"):
        b = load_config(None, name).bearing
        assert b.material == "rigid" and b.deformation_model == "none" and b.reduced_modulus_Pa == INF
    assert load_config(None, "default", ('bearing.material="rigid"',)).bearing.reduced_modulus_Pa == INF
    mom = load_config(None, "default", ('bearing.material="mom"',)).bearing
    # CoCrMo/CoCrMo 230 GPa, nu 0.3: E* = 230e9 / (2 * 0.91) = 126.37 GPa
    assert mom.reduced_modulus_Pa == pytest.approx(126.3736e9, rel=1e-5) and mom.deformation_model == "half-space"
    coc = load_config(None, "default", ("bearing.material=coc",)).bearing
    assert coc.reduced_modulus_Pa == pytest.approx(380e9 / (2 * (1 - 0.26 ** 2)), rel=1e-12)
    mop = load_config(None, "default", ("bearing.material=mop",)).bearing
    # head CoCrMo against the UHMWPE liner (1 GPa, 0.4): E* = 1 / (0.91/230e9 + 0.84/1e9) = 1.1849 GPa
    assert mop.reduced_modulus_Pa == pytest.approx(1.18490e9, rel=1e-5)
    assert mop.deformation_model == "constrained-column" and mop.liner_thickness_m == 8e-3
    assert load_config(None, "default", ("bearing.material=cop",)).bearing.deformation_model == "constrained-column"
    zta = load_config(None, "default", ("bearing.material=coc-zta",)).bearing
    assert zta.head_E_Pa == 358e9 and zta.cup_nu == 0.22
    over = load_config(None, "default", ("bearing.material=mom", "bearing.head_Rq_m=5e-9")).bearing
    assert over.head_Rq_m == 5e-9 and over.cup_Rq_m == pytest.approx(12.5e-9, rel=1e-12)
    assert over.combined_Rq_m == pytest.approx(math.hypot(5e-9, 12.5e-9), rel=1e-12)
    # the mop pair with the half-space model chosen explicitly is allowed (thick-liner limit)
    assert load_config(None, "default", ("bearing.material=mop", 'bearing.deformation="half-space"')
                       ).bearing.deformation_model == "half-space"


def test_contact_models_are_read_from_the_contact_registry():
    """config.CONTACT_MODELS is the registry's wired names on every access: a model
    registered after import is accepted by [contact], an unwired one is refused."""
    import hipmj.config as C
    from hipmj.contact import CONTACT_MODELS, ContactModel, contact_model_names, register_contact_model
    assert C.CONTACT_MODELS == contact_model_names(wired_only=True) == ("none", "asperity", "greenwood-tripp")
    register_contact_model(ContactModel("test-wired", "a test model"))
    register_contact_model(ContactModel("test-unwired", "a test model", wired=False))
    try:
        assert "test-wired" in C.CONTACT_MODELS and "test-unwired" not in C.CONTACT_MODELS
        assert C.Contact(model="test-wired").model == "test-wired"
        with pytest.raises(ConfigError, match="contact.model"):
            C.Contact(model="test-unwired")
    finally:
        del CONTACT_MODELS["test-wired"], CONTACT_MODELS["test-unwired"]
    assert C.CONTACT_MODELS == ("none", "asperity", "greenwood-tripp")
