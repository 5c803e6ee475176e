"""Cash-Karp RK45 (hipmj.integrate): tableau, order, error estimate, step control."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hipmj.errors import ConfigError, HipmjError
from hipmj.integrate import (CK_A, CK_B4, CK_B5, CK_C, AdaptiveCashKarp, StepControl,
                             StepSizeUnderflow, cash_karp_step)

W = 2.0  # rad/s, oscillator x'' = -W^2 x


def osc_rhs(t, y, i):
    return np.array([y[1], -W * W * y[0]])


def osc_exact(t, x0=1.0, v0=0.0):
    return np.array([x0 * math.cos(W * t) + v0 / W * math.sin(W * t),
                     -x0 * W * math.sin(W * t) + v0 * math.cos(W * t)])


def fixed_step_error(h, T=5.0):
    y = np.array([1.0, 0.0])
    k = np.empty((6, 2))
    n = int(round(T / h))
    t = 0.0
    for _ in range(n):
        y, _, k = cash_karp_step(osc_rhs, t, y, h, k)
        t += h
    return np.max(np.abs(y - osc_exact(t)))


def test_tableau_consistency():
    # row sums of A are the nodes; both weight sets sum to 1; lower triangular
    np.testing.assert_allclose(CK_A.sum(axis=1), CK_C, rtol=0, atol=1e-15)
    assert CK_B5.sum() == pytest.approx(1.0, abs=1e-15)
    assert CK_B4.sum() == pytest.approx(1.0, abs=1e-15)
    assert np.all(np.triu(CK_A) == 0)
    # 5th-order conditions b.c^(q-1) = 1/q, q = 1..5; the 4th-order set fails q = 5
    for q in range(1, 6):
        assert CK_B5 @ CK_C ** (q - 1) == pytest.approx(1.0 / q, abs=1e-14)
    assert abs(CK_B4 @ CK_C ** 4 - 0.2) > 1e-4
    assert CK_B5[5] == pytest.approx(512 / 1771) and CK_B4[4] == pytest.approx(277 / 14336)


def test_single_step_matches_analytic():
    y5, y4, k = cash_karp_step(osc_rhs, 0.0, np.array([1.0, 0.0]), 0.01)
    np.testing.assert_allclose(y5, osc_exact(0.01), rtol=0, atol=1e-14)
    assert np.max(np.abs(y4 - osc_exact(0.01))) < 1e-11
    assert k.shape == (6, 2)
    np.testing.assert_array_equal(k[0], [0.0, -W * W])


def test_stage_indices_and_times():
    seen = []

    def rhs(t, y, i):
        seen.append((i, t))
        return np.zeros(1)

    cash_karp_step(rhs, 1.0, np.zeros(1), 0.5)
    assert [i for i, _ in seen] == [0, 1, 2, 3, 4, 5]
    np.testing.assert_allclose([t for _, t in seen], 1.0 + 0.5 * CK_C)


def test_fixed_step_global_order_5():
    e1 = fixed_step_error(0.1)
    e2 = fixed_step_error(0.05)
    order = math.log2(e1 / e2)
    assert 4.7 <= order <= 5.3, (e1, e2, order)
    assert e1 < 1e-5


def test_embedded_estimate_scales_like_h5():
    y0 = np.array([1.0, 0.3])
    est = []
    loc5 = []
    for h in (0.2, 0.1, 0.05):
        y5, y4, _ = cash_karp_step(osc_rhs, 0.0, y0, h)
        est.append(np.max(np.abs(y5 - y4)))
        loc5.append(np.max(np.abs(y5 - osc_exact(h, 1.0, 0.3))))
    orders = [math.log2(est[i] / est[i + 1]) for i in range(2)]
    for o in orders:
        assert 4.7 <= o <= 5.3, orders
    # the propagated 5th-order solution's local error is one order higher (h^6)
    o5 = math.log2(loc5[1] / loc5[2])
    assert 5.6 <= o5 <= 6.4, o5


@pytest.mark.parametrize("rule", ["standard", "pi", "halving"])
def test_adaptive_meets_tolerance(rule):
    tol = 1e-8
    ctl = StepControl(atol=tol, rtol=0.0, h_initial=1e-3, rule=rule)
    rejects = []
    integ = AdaptiveCashKarp(osc_rhs, 2, ctl, on_reject=lambda: rejects.append(1))
    T = 5.0
    steps = list(integ.advance(0.0, np.array([1.0, 0.0]), T))
    t, y = steps[-1].t, steps[-1].y
    assert t == T
    err = np.max(np.abs(y - osc_exact(T)))
    assert err < 10 * tol, err
    assert all(s.err_norm <= 1.0 for s in steps)
    assert sum(s.n_rejected for s in steps) == len(rejects) == integ.n_rejected
    assert integ.n_rhs == 6 * (integ.n_accepted + integ.n_rejected)
    # it did adapt: far fewer steps than a 1e-3 fixed step would take
    assert len(steps) < 0.2 * T / 1e-3


def test_rejection_calls_on_reject_and_shrinks():
    ctl = StepControl(atol=1e-10, rtol=0.0, h_initial=1.0, h_max=1.0, rule="halving")
    calls = []
    integ = AdaptiveCashKarp(osc_rhs, 2, ctl, on_reject=lambda: calls.append(integ.h))
    s = integ.step(0.0, np.array([1.0, 0.0]))
    assert s.n_rejected == len(calls) > 0
    # halving rule: the accepted step is h_initial / 2^n_rejected exactly
    assert s.h_used == 1.0 / 2 ** s.n_rejected
    assert s.err_norm <= 1.0


def test_per_component_atol_and_h_cap():
    caps = []

    def cap(t, y):
        caps.append(t)
        return 0.01

    ctl = StepControl(atol=np.array([1e-6, 1e-3]), rtol=0.0, h_initial=1e-3, h_cap_fn=cap)
    integ = AdaptiveCashKarp(osc_rhs, 2, ctl)
    steps = list(integ.advance(0.0, np.array([1.0, 0.0]), 1.0))
    assert max(s.h_used for s in steps) <= 0.01 * (1 + 1e-12)
    assert steps[-1].t == 1.0 and len(caps) >= len(steps)
    with pytest.raises(ConfigError):
        AdaptiveCashKarp(osc_rhs, 2, StepControl(atol=np.ones(3)))


def test_max_steps_and_generator_resumes():
    integ = AdaptiveCashKarp(osc_rhs, 2, StepControl(atol=1e-9, rtol=0.0, h_initial=1e-4))
    steps = list(integ.advance(0.0, np.array([1.0, 0.0]), 1.0, max_steps=3))
    assert len(steps) == 3 and steps[-1].t < 1.0
    rest = list(integ.advance(steps[-1].t, steps[-1].y, 1.0))
    np.testing.assert_allclose(rest[-1].y, osc_exact(1.0), atol=1e-7)


def test_underflow_raises_with_t_and_y():
    def bad(t, y, i):
        return np.array([y[1], np.nan if t > 0.5 else -y[0]])

    ctl = StepControl(atol=1e-8, h_initial=1e-2, h_min=1e-9)
    integ = AdaptiveCashKarp(bad, 2, ctl)
    with pytest.raises(StepSizeUnderflow) as info:
        for _ in integ.advance(0.0, np.array([1.0, 0.0]), 1.0):
            pass
    exc = info.value
    assert isinstance(exc, HipmjError)
    assert 0.49 < exc.t <= 0.5 and exc.y.shape == (2,) and exc.h < 1e-9
    assert "t =" in str(exc)


def test_control_validation():
    with pytest.raises(ConfigError, match="rule"):
        StepControl(rule="bogus")
    with pytest.raises(ConfigError, match="atol"):
        StepControl(atol=-1.0)
    with pytest.raises(ConfigError, match="h_initial"):
        StepControl(h_initial=1e-20, h_min=1e-13)
