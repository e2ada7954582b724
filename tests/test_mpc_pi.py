"""The PI baseline: symmetric-optimum gains, anti-windup, interface."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from fem_plant.rig import RigSpec
from mpc import MPCError, PIController, defaults, hub_dynamics, symmetric_optimum


def test_hub_dynamics_of_the_paper_rig() -> None:
    """Tables II, III: J = 0.14 + 0.17955/3 kg m^2, K = 0.3979*0.06/0.95, tau = J/0.95."""
    K, tau = hub_dynamics(RigSpec.paper())
    J = 0.14 + 2700 * 0.035 * 0.0019 / 3
    assert K == pytest.approx(0.3979 * 0.06 / 0.95, rel=1e-12)
    assert tau == pytest.approx(J / 0.95, rel=1e-12)


def test_symmetric_optimum_gives_45_degrees_phase_margin() -> None:
    """Independent check of the tuning rule: the loop kp(1 + ki/(kp s)) K/(s(tau s + 1)),
    crossover found numerically, has the phase margin asin((a^2-1)/(a^2+1)) = 45 deg for
    a = 1 + sqrt(2) (1e-9 deg: brentq to machine precision on a smooth function)."""
    K, tau = hub_dynamics(RigSpec.paper())
    kp, ki = symmetric_optimum(K, tau)

    def loop(w: float) -> complex:
        s = 1j * w
        return (kp + ki / s) * K / (s * (tau * s + 1.0))

    wc = brentq(lambda w: abs(loop(w)) - 1.0, 0.01, 100.0, xtol=1e-14)
    pm = 180.0 + math.degrees(np.angle(loop(wc)))
    assert pm == pytest.approx(45.0, abs=1e-9)
    assert wc == pytest.approx(1.0 / ((1 + math.sqrt(2)) * tau), rel=1e-9)
    # the module defaults are these gains
    assert (defaults.PI_KP, defaults.PI_KI) == pytest.approx((kp, ki), rel=1e-12)
    pi = PIController.symmetric_optimum(RigSpec.paper())
    assert (pi.kp, pi.ki) == pytest.approx((kp, ki), rel=1e-12)


def test_pi_law_and_anti_windup() -> None:
    pi = PIController(kp=10.0, ki=5.0, Ts=0.01)
    u = pi.step(np.array([0.0, 0.3]), np.array([0.1, 0.0]))
    np.testing.assert_allclose(u, [1.0, 0.0])  # kp e, integrator still 0; v_p = 0
    assert pi.last.integral == pytest.approx(5.0 * 0.01 * 0.1)
    # a huge error saturates at +50 V and the integrator does not wind up
    for _ in range(100):
        u = pi.step(np.zeros(2), np.array([100.0, 0.0]))
        assert u[0] == 50.0 and u[1] == 0.0
        assert pi.last.saturated
    assert pi.last.integral == pytest.approx(5.0 * 0.01 * 0.1)
    # the error reverses: the output leaves the limit at once (no wound-up integral)
    u = pi.step(np.zeros(2), np.array([-0.1, 0.0]))
    assert u[0] == pytest.approx(-1.0 + 5.0 * 0.01 * 0.1)


def test_pi_bad_arguments() -> None:
    with pytest.raises(ValueError, match=r"^kp:"):
        PIController(kp=-1.0)
    with pytest.raises(ValueError, match=r"^ki:"):
        PIController(ki=float("nan"))
    with pytest.raises(ValueError, match=r"^u_min:"):
        PIController(u_min=10.0, u_max=-10.0)
    with pytest.raises(ValueError, match=r"^Ts:"):
        PIController(Ts=0.0)
    with pytest.raises(MPCError, match=r"^a:"):
        symmetric_optimum(1.0, 1.0, a=1.0)
    pi = PIController()
    with pytest.raises(ValueError, match=r"^y_measured:"):
        pi.step(np.array([np.nan, 0.0]), np.zeros(2))
    with pytest.raises(ValueError, match=r"^reference:"):
        pi.step(np.zeros(2), np.zeros(3))
