"""The wheel runs anywhere: built from this checkout, installed into a fresh virtual
environment (which sees this environment's dependencies, so no network), and run from a
folder outside the checkout, it finds its MJCF model and gait table (shipped from the
repository's models/ and data/) and gives the numbers the checkout gives."""
import json
import os
import shutil
import site
import subprocess
import sys
import venv
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent

pytest.importorskip("wheel", reason="building the wheel needs the 'wheel' package (.ci/run installs it)")


def _sh(args, cwd, env, timeout=900):
    p = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, f"{args} failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return p.stdout


@pytest.mark.slow
def test_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["NUMBA_NUM_THREADS"] = "1"
    # build from a clean copy: setuptools' in-tree build/ folder would carry stale files
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", "build", "*.egg-info", ".venv*", "results", "__pycache__", ".hypothesis", ".pytest_cache", "*.rrd"))
    dist = tmp_path / "dist"
    _sh([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist),
         str(src)], cwd=tmp_path, env=env)
    whl = next(dist.glob("hipmj-*.whl"))
    # a fresh environment that sees this one's packages (the dependencies, pip) but not its
    # hipmj: a .pth line adds a folder to sys.path without running the .pth files in it
    # (an editable install's finder among them); works from a venv (CI) and from the system
    venv.EnvBuilder(with_pip=False).create(tmp_path / "venv")
    py = str(tmp_path / "venv" / "bin" / "python")
    own = Path(_sh([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp_path, env).strip())
    (own / "_hipmj_test_deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    _sh([py, "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(whl)], cwd=tmp_path, env=env)
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = _sh([py, "-c", "import hipmj, hipmj.model, hipmj.gait; print(hipmj.__file__); "
                 "print(hipmj.model.DEFAULT_MODEL_PATH); print(hipmj.gait.bundled_gait_path())"], work, env).split()
    for p in where:   # the installed package and its shipped files, not the checkout's
        assert Path(p).resolve().is_relative_to((tmp_path / "venv").resolve()), where
    hipmj_cmd = str(tmp_path / "venv" / "bin" / "hipmj")
    film = json.loads(_sh([hipmj_cmd, "film", "--n", "16", "--e", "0,27,0", "--omega", "0,0,2", "--json",
                            "--set", 'bearing.material="rigid"'], work, env))
    # h = c - |e| at the film's thinnest point (Eq. 15): 30 - 27 um
    assert film["hmin_um"] == pytest.approx(3.0, rel=1e-9)
    # the same solve in this checkout's process gives the same force
    from hipmj.config import Fluid, Geometry, GridSpec, SolverOptions
    from hipmj.film import FilmSolver, FilmState
    r = FilmSolver(Geometry(), Fluid(), GridSpec(16, 16, 45.0), SolverOptions(), "goenka-booker", False).solve(
        FilmState.of([0.0, 27e-6, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 2.0]), warm=False)
    np.testing.assert_allclose(film["force_N"], r.force_N, rtol=1e-12)
    _sh([hipmj_cmd, "run", "--set", "grid.n_theta=16", "--set", "grid.n_phi=16", "--set", "output.plots=false",
         "--until", "0.004", "--out", "r", "--no-progress"], work, env)
    s = json.loads((work / "r" / "summary.json").read_text())
    assert s["status"] == "completed" and s["t_end_s"] == pytest.approx(0.004, abs=1e-15)
    assert (work / "r" / "run.rrd").stat().st_size > 0 and s["steps"] >= 1
