"""The one damped-Newton solver of hipmj, for a 3-vector force balance R(x) = 0.

Used by the steady load balance (`hipmj.equilibrium`: x = e, fresh finite-difference
Jacobian each iteration, backtracking that keeps the head inside the clearance), the
validation's half-Sommerfeld balance (the same, on another force) and the massless
dynamics mode (`hipmj.dynamics.massless`: x = de/dt, a Broyden-updated Jacobian kept
between calls and refreshed when Newton stalls or progresses poorly).

Each iteration: the Newton step s = -J^-1 R, then the first of lam = l0, l0/2, l0/4, ...
(at most `max_halvings` tries) whose trial point x_t (x + lam s, or the caller's `retract`)
is admissible and lowers the residual, |R(x_t)| < (1 - decrease * lam) |R(x)|, or once
lam < min_lam. It stops when |R| <= tol (checked before each iteration). A failure raises
`NewtonFailure`, which each caller turns into its own error with its own message.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["DampedNewton", "NewtonFailure", "NewtonResult"]


class NewtonFailure(Exception):
    """Newton did not converge. reason: 'stalled' (no step length lowered the residual),
    'singular' (the Jacobian could not be solved) or 'iterations' (max_iter reached);
    x and residual_norm: where it stopped."""

    def __init__(self, reason: str, x: np.ndarray, residual_norm: float):
        super().__init__(f"{reason} at |R| = {residual_norm:.3e}")
        self.reason = reason
        self.x = x
        self.residual_norm = residual_norm


class NewtonResult:
    __slots__ = ("x", "R", "extra", "iterations")

    def __init__(self, x, R, extra, iterations):
        self.x, self.R, self.extra, self.iterations = x, R, extra, iterations


class DampedNewton:
    """Damped Newton with a pluggable Jacobian.

    jacobian(x, R, J_previous) -> J (3 x 3): a finite-difference Jacobian at x (J_previous
    is the one it replaces, None at first: it may set the difference step's scale).
    broyden: False: a fresh Jacobian every iteration, a singular one is a failure; True:
    the Jacobian (`self.J`, kept between calls) is Broyden-updated with each step taken
    and refreshed once per solve when the backtracking fails or a step lowers the residual
    by less than half; a singular one is dropped and rebuilt.
    admissible(x) -> bool: trial points outside are halved without evaluating R.
    first_lam(x, s) -> float: the first step length tried (default 1).
    retract(x, s, lam) -> x_trial: the trial point of step length lam (default x + lam s;
    it must agree with that to first order in lam s, so that convergence stays quadratic).
    trial_errors: exceptions of the residual at a trial point that count as a failed try.
    """

    def __init__(self, jacobian: Callable, *, max_iter: int = 60, max_halvings: int = 30,
                 decrease: float = 1e-4, min_lam: float = 1e-3, broyden: bool = False,
                 admissible: Callable | None = None, first_lam: Callable | None = None,
                 retract: Callable | None = None, trial_errors: tuple = ()):
        self.jacobian = jacobian
        self.max_iter = max_iter
        self.max_halvings = max_halvings
        self.decrease = decrease
        self.min_lam = min_lam
        self.broyden = broyden
        self.admissible = admissible
        self.first_lam = first_lam
        self.retract = retract
        self.trial_errors = trial_errors
        self.J: np.ndarray | None = None

    def solve(self, residual: Callable, x, R, extra, tol: float) -> NewtonResult:
        """Solve residual(x) -> (R, extra) = 0 to |R| <= tol from x, whose residual R (and
        extra, e.g. the film there) the caller has already computed."""
        refreshed = False
        if not self.broyden:
            self.J = None
        for it in range(self.max_iter):
            rn = float(np.linalg.norm(R))
            if rn <= tol:
                return NewtonResult(x, R, extra, it)
            if self.J is None or not self.broyden:
                self.J = self.jacobian(x, R, self.J)
                refreshed = True
            try:
                step = -np.linalg.solve(self.J, R)
            except np.linalg.LinAlgError:
                if not self.broyden:
                    raise NewtonFailure("singular", x, rn) from None
                self.J = None
                continue
            lam = 1.0 if self.first_lam is None else self.first_lam(x, step)
            for _ in range(self.max_halvings):
                xn = x + lam * step if self.retract is None else self.retract(x, step, lam)
                if self.admissible is None or self.admissible(xn):
                    try:
                        Rn, extra_n = residual(xn)
                        if np.linalg.norm(Rn) < (1.0 - self.decrease * lam) * rn or lam < self.min_lam:
                            break
                    except self.trial_errors:
                        pass
                lam *= 0.5
            else:
                if self.broyden and not refreshed:
                    self.J = self.jacobian(x, R, self.J)
                    refreshed = True
                    continue
                raise NewtonFailure("stalled", x, rn)
            if self.broyden:
                # Broyden (good) update with the step taken: J += (dR - J s) s^T / s.s
                s = xn - x
                self.J += np.outer((Rn - R) - self.J @ s, s) / float(s @ s)
            x, R, extra = xn, Rn, extra_n
            if self.broyden and float(np.linalg.norm(R)) > 0.5 * rn and not refreshed:
                # poor progress: refresh the Jacobian at the new point
                self.J = self.jacobian(x, R, self.J)
                refreshed = True
        raise NewtonFailure("iterations", x, float(np.linalg.norm(R)))
