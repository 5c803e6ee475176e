"""The MuJoCo hip model (hipmj.model) and its coupling to the Cash-Karp integrator."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hipmj.errors import ConfigError, ModelError
from hipmj.integrate import AdaptiveCashKarp, StepControl
from hipmj.model import (DEFAULT_MODEL_PATH, HipModel, accelerations,
                         installed_control_callback, load_model, load_model_from_string)

G = np.array([1.3, -4.2, -8.7])          # m/s^2, an off-axis grid-frame gravity
F = np.array([0.31, -0.12, 2.05])        # N
TQ = np.array([1e-3, -2e-3, 5e-4])       # N m


@pytest.fixture(autouse=True)
def _no_leftover_callback(tmp_path, monkeypatch):
    # the deliberately broken models make MuJoCo write MUJOCO_LOG.TXT into the cwd
    monkeypatch.chdir(tmp_path)
    mujoco.set_mjcb_control(None)
    yield
    mujoco.set_mjcb_control(None)


@pytest.fixture(scope="module")
def xml() -> str:
    return DEFAULT_MODEL_PATH.read_text()


def test_bundled_model_layout():
    hip = load_model()
    m = hip.model
    assert hip.head_mass() == pytest.approx(0.1)
    assert hip.qpos_adr_translation == slice(0, 3) and hip.qvel_adr_translation == slice(0, 3)
    assert hip.qpos_adr_rotation == slice(3, 7) and hip.qvel_adr_rotation == slice(3, 6)
    np.testing.assert_allclose(m.body_inertia[hip.head_body_id], 0.4 * 0.1 * 0.01397 ** 2,
                               rtol=1e-6)
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "head_sphere")
    assert m.geom_size[gid, 0] == pytest.approx(0.01397)
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    assert np.all(m.dof_damping == 0)
    # cup shell: all vertices at 14 mm, on the apex side, apex along (-sin45, cos45, 0)
    d = hip.data
    hip.forward()
    cg = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "cup_shell")
    mid = m.geom_dataid[cg]
    v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    vw = v @ d.geom_xmat[cg].reshape(3, 3).T + d.geom_xpos[cg]
    apex = np.array([-np.sqrt(0.5), np.sqrt(0.5), 0.0])
    np.testing.assert_allclose(np.linalg.norm(vw, axis=1), 0.014, rtol=1e-6)
    assert (vw @ apex).min() > -1e-8 and (vw @ apex).max() == pytest.approx(0.014, rel=1e-6)


def test_free_fall_with_integrator():
    hip = load_model(gravity_grid=G)
    np.testing.assert_array_equal(hip.gravity, G)
    hip.set_rotation([1, 0, 0, 0], [0, 0, 0])
    hip.set_wrench(np.zeros(3), np.zeros(3))
    dy = np.empty(6)
    acc = np.empty(3)

    def rhs(t, y, i):
        accelerations(hip, t, y, out=acc)
        dy[:3] = y[3:]
        dy[3:] = acc
        return dy

    T = 0.02
    integ = AdaptiveCashKarp(rhs, 6, StepControl(atol=1e-12, rtol=1e-10, h_initial=1e-4))
    *_, last = integ.advance(0.0, np.zeros(6), T)
    assert last.t == T
    np.testing.assert_allclose(last.y[:3], 0.5 * G * T ** 2, rtol=1e-9, atol=0)
    np.testing.assert_allclose(last.y[3:], G * T, rtol=1e-9, atol=0)
    # the last rhs call was stage 5 of the last step, at c6 = 7/8 of it
    assert hip.time == pytest.approx(T - last.h_used / 8, rel=1e-12)


@pytest.mark.parametrize("mass", [None, 0.05])
def test_callback_force_gives_F_over_m_plus_g(mass):
    hip = load_model(head_mass_kg=mass, gravity_grid=G)
    m = 0.1 if mass is None else mass
    assert hip.head_mass() == m
    np.testing.assert_allclose(hip.model.body_inertia[hip.head_body_id],
                               0.4 * m * 0.01397 ** 2, rtol=1e-6)
    calls = []

    def cb(model, data):
        calls.append(data.time)
        hip.set_wrench(F, TQ)

    # xfrc_applied is zero before the call: the force written inside the callback must act
    # in this same mj_forward, not one call late.
    assert np.all(hip.data.xfrc_applied == 0)
    with installed_control_callback(cb):
        a = accelerations(hip, 0.25, np.r_[1e-6, -2e-6, 3e-6, 1e-3, 0, -1e-3])
    assert calls == [0.25]
    np.testing.assert_allclose(a, F / m + G, rtol=1e-12)
    # the other path: wrench evaluated in Python before mj_forward, no callback
    hip.set_wrench(np.zeros(3), np.zeros(3))
    a2 = accelerations(hip, 0.0, np.zeros(6), wrench_fn=lambda t, y: (F, TQ))
    np.testing.assert_allclose(a2, F / m + G, rtol=1e-12)


def test_mass_change_changes_acceleration():
    a = {}
    for mass in (0.1, 0.05):
        hip = load_model(head_mass_kg=mass, gravity_grid=np.zeros(3))
        hip.set_wrench(F, np.zeros(3))
        a[mass] = accelerations(hip, 0.0, np.zeros(6))
    np.testing.assert_allclose(a[0.05], 2.0 * a[0.1], rtol=1e-12)
    np.testing.assert_allclose(a[0.1], F / 0.1, rtol=1e-12)
    with pytest.raises(ConfigError, match="head_mass_kg"):
        load_model(head_mass_kg=-1.0)


def test_callback_context_restores_previous_even_on_exception():
    def previous(m, d):
        pass

    def mine(m, d):
        raise RuntimeError("inside mj_forward")

    hip = load_model()
    mujoco.set_mjcb_control(previous)
    with pytest.raises(RuntimeError, match="inside mj_forward"):
        with installed_control_callback(mine):
            assert mujoco.get_mjcb_control() is mine
            hip.forward()
    assert mujoco.get_mjcb_control() is previous
    with installed_control_callback(None):
        assert mujoco.get_mjcb_control() is None
    assert mujoco.get_mjcb_control() is previous


def test_state_roundtrip_and_rollback_bitwise():
    hip = load_model(gravity_grid=G)
    hip.set_translation([2e-6, -5e-6, 2.9e-5], [-0.0052, 0.0018, 0.0006])
    hip.set_rotation([0.9, 0.1, -0.3, 0.2], [0.3564, 0.2348, -0.4262])
    hip.time = 0.125

    def cb(model, data):  # a force that depends on the state and time
        hip.set_wrench(F * (1 + data.qpos[0] * 1e4) + data.time, TQ)

    s0 = hip.get_state()
    assert s0.shape == (hip.state_size,)
    hip.data.qpos[0] += 1.0              # a copy, not a view
    assert s0[1] == 2e-6
    hip.set_state(s0)
    np.testing.assert_array_equal(hip.get_state(), s0)

    with installed_control_callback(cb):
        mujoco.mj_step(hip.model, hip.data)
        hip.forward()
        qacc1, qpos1 = hip.data.qacc.copy(), hip.data.qpos.copy()
        hip.set_state(s0)
        mujoco.mj_step(hip.model, hip.data)
        hip.forward()
    assert np.array_equal(hip.data.qacc, qacc1) and np.array_equal(hip.data.qpos, qpos1)
    assert hip.time == pytest.approx(0.125 + 1e-6)
    with pytest.raises(ConfigError):
        hip.set_state(s0[:-1])


def test_prescribed_rotation_leaves_translation_unchanged():
    hip = load_model(gravity_grid=G)
    hip.set_wrench(F, TQ)
    a0 = accelerations(hip, 0.0, np.zeros(6))
    q = np.array([0.5, -0.4, 0.7, 0.3])
    q /= np.linalg.norm(q)
    omega = np.array([40.0, -25.0, 60.0])       # rad/s, far above gait rates
    hip.set_rotation(q, omega)
    a1 = accelerations(hip, 0.0, np.r_[1e-5, 2e-5, -1e-5, 0.01, -0.02, 0.005])
    np.testing.assert_allclose(a1, a0, rtol=1e-13, atol=0)
    np.testing.assert_allclose(a1, F / 0.1 + G, rtol=1e-12)
    # the world-frame angular velocity arrives as written (ball qvel is body-local)
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(hip.model, hip.data, mujoco.mjtObj.mjOBJ_BODY,
                             hip.head_body_id, vel, 0)
    np.testing.assert_allclose(vel[:3], omega, rtol=1e-12)
    np.testing.assert_allclose(hip.data.xquat[hip.head_body_id], q, rtol=1e-12)
    # mass matrix: no slide/ball coupling
    M = np.zeros((hip.model.nv, hip.model.nv))
    mujoco.mj_fullM(hip.model, hip.data, M)  # MuJoCo >= 3.3 signature (m, d, dst)
    assert np.all(M[:3, 3:] == 0) and np.all(M[3:, :3] == 0)
    np.testing.assert_allclose(np.diag(M)[:3], 0.1, rtol=1e-15)


@pytest.mark.parametrize("edit, named", [
    (('name="head_y"', 'name="head_yy"'), "head_y"),
    (('name="head_rotation" type="ball"', 'name="head_rot" type="ball"'), "head_rotation"),
    (('<body name="cup"', '<body name="acetabulum"'), "cup"),
    (('<body name="head"', '<body name="femoral_head"'), "head"),
    (('name="head_z" type="slide"', 'name="head_z" type="hinge"'), "head_z"),
])
def test_missing_body_or_joint_raises(xml, edit, named):
    bad = xml.replace(*edit)
    assert bad != xml
    with pytest.raises(ModelError, match=f"'{named}'"):
        load_model_from_string(bad)


def test_other_model_errors(xml, tmp_path):
    with pytest.raises(ModelError, match="mass"):
        load_model_from_string(xml.replace('mass="0.1"', 'mass="0"'))
    with pytest.raises(ModelError, match="centre of mass"):
        load_model_from_string(xml.replace('<inertial pos="0 0 0"', '<inertial pos="0 0 1e-3"'))
    with pytest.raises(ModelError, match="compile"):
        load_model_from_string("<mujoco><worldbody><bogus/></worldbody></mujoco>")
    with pytest.raises(ConfigError):
        load_model(tmp_path / "nope.xml")
    # extra user bodies are allowed
    extra = xml.replace("</worldbody>", '<body name="marker" pos="0 0 0.05">'
                        '<geom type="box" size="0.001 0.001 0.001" contype="0" '
                        'conaffinity="0"/></body></worldbody>')
    assert isinstance(load_model_from_string(extra), HipModel)
