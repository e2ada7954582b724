"""studies.mpc_design: the MPC's design rules (issue 21 item 1), each against a reference.

References: closed forms (the rigid hub's lag settling 3 J / B, G5; the frictionless
time-optimal move 2 sqrt(theta J / T)); an independent ODE integration of the bang-bang
move with friction (scipy's solve_ivp); the free-hub frequencies of docs/modeling.md R /
the paper job's Table I for the mode rule; a second rig, ten times heavier, for the scale
invariance; issue 21's targets for the rig without an actuator.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from fem_plant.rig import RigSpec
from mpc.analysis import linear_controller
from mpc.errors import MPCError
from reduced_model import AssumedModesModel, LinearPlant
from studies import mpc_design as rules
from studies.controllers import TUNINGS, make_mpc

ROOT = Path(__file__).resolve().parents[1]
TORQUE_LINK = ROOT / "benchmarks" / "rigs" / "torque_link.toml"
FLEXGAGE = ROOT / "studies" / "rigs" / "quanser_flexgage.toml"
TS = 0.01


def _model(rig: RigSpec, n_modes: int = 1, Ts: float = TS):
    return AssumedModesModel(rig, n_modes).discretize(Ts)


# ------------------------------------------------------------------ time-optimal move
def test_time_optimal_move_without_friction_is_the_closed_form() -> None:
    """B = 0: half the move accelerating at T / J, half braking: 2 sqrt(theta J / T)."""
    assert rules.time_optimal_move(1.0, 0.2, 0.0, 3.0) == 2.0 * math.sqrt(1.0 * 0.2 / 3.0)


@pytest.mark.parametrize(("J", "B", "T"), [(0.19985, 0.95, 3.0), (0.51, 0.2, 7.2)])
def test_time_optimal_move_with_friction_against_an_ode(J: float, B: float, T: float) -> None:
    """The paper's hub (0.581 s for 57 degrees) and a heavy one: the switch time found by
    brentq on an RK45 integration of J w' + B w = +-T (rtol 1e-10), braking until w = 0,
    gives the same duration to 1e-6 s (the integration's tolerance)."""
    theta = 0.9948

    def stop(t1: float) -> tuple[float, float]:
        acc = solve_ivp(lambda t, x: [x[1], (T - B * x[1]) / J], (0, t1), [0, 0],
                        rtol=1e-11, atol=1e-12)  # fmt: skip
        halt = lambda t, x: x[1]  # noqa: E731
        halt.terminal, halt.direction = True, -1  # type: ignore[attr-defined]
        brake = solve_ivp(lambda t, x: [x[1], (-T - B * x[1]) / J], (0, 10.0), acc.y[:, -1],
                          events=halt, rtol=1e-11, atol=1e-12)  # fmt: skip
        return float(brake.y_events[0][0][0]), t1 + float(brake.t_events[0][0])

    t1 = brentq(lambda s: stop(s)[0] - theta, 1e-6, 5.0, xtol=1e-12)
    assert rules.time_optimal_move(theta, J, B, T) == pytest.approx(stop(t1)[1], abs=1e-6)


def test_time_optimal_move_names_a_bad_value() -> None:
    with pytest.raises(ValueError, match=r"^theta: must be positive"):
        rules.time_optimal_move(0.0, 1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match=r"^friction: must be >= 0"):
        rules.time_optimal_move(1.0, 1.0, -1.0, 1.0)


# --------------------------------------------------------------------------- horizon
@pytest.mark.parametrize(
    "change", [{}, {"tip_mass": 0.05}, {"hub": {"friction": 2.0}}], ids=["paper", "payload", "B"]
)
def test_the_horizon_spans_the_hub_lag_by_g5(change) -> None:
    """G5: p - m whole blocks of m samples spanning 3 J / B (closed form); on the paper's
    rig 0.6311 s: 64 samples, 13 blocks, p = 70, the paper's horizon."""
    rig = RigSpec.paper().replace(**change)
    mpc = make_mpc(rig, _model(rig))
    lag = 3.0 * rig.rigid_inertia / rig.first_order_hub.friction
    assert mpc.design.hub_settling_time == pytest.approx(lag, rel=1e-12)
    assert mpc.problem.p == 5 + 5 * math.ceil(lag / (5 * TS))
    assert (mpc.problem.p - 5) * TS >= lag  # G5's inequality
    if not change:
        assert mpc.problem.p == 70 and mpc.design.horizon_rule == "hub lag 3 J / B"


def test_a_frictionless_hub_takes_the_move_time() -> None:
    """No friction: the lag never settles (3 J / B = inf), so the horizon spans the move:
    the frictionless time-optimal move (closed form) plus the linear law's 95 % settling."""
    rig = RigSpec.paper().replace(hub={"friction": 0.0})
    mpc = make_mpc(rig, _model(rig))
    d = mpc.design
    assert rules.hub_lag_settling_time(rig) == math.inf and d.horizon_rule.startswith("move")
    torque = rig.first_order_hub.torque_constant * rig.amplifier.motor_voltage_max
    bang = 2.0 * math.sqrt(rules.DESIGN_SET_POINT * rig.rigid_inertia / torque)
    pb = mpc.problem
    linear = rules.linear_hub_settling_time(
        _model(rig), pb.input_scale, pb.output_scale, pb.output_weights, pb.move_weights,
    )  # fmt: skip
    assert d.hub_settling_time == pytest.approx(bang + linear, abs=1e-12)
    assert pb.p == 5 + 5 * math.ceil(d.hub_settling_time / (5 * TS))
    # a longer move asks for a longer horizon
    longer = make_mpc(rig, _model(rig), set_point=4.0 * rules.DESIGN_SET_POINT)
    assert longer.design.hub_settling_time == pytest.approx(2 * bang + linear, abs=1e-12)


def test_given_horizons_win_and_bad_ones_are_named() -> None:
    rig = RigSpec.paper()
    assert make_mpc(rig, _model(rig), p=33).problem.p == 33
    assert make_mpc(rig, _model(rig), p=33).design.horizon_rule == "given"
    with pytest.raises(ValueError, match=r"^p: must be an integer >= 1"):
        make_mpc(rig, _model(rig), p=0)
    with pytest.raises(ValueError, match=r"^m: must not exceed p = 3, got 5"):
        make_mpc(rig, _model(rig), p=3)
    with pytest.raises(ValueError, match=r"^set_point: must be a finite non-zero angle"):
        make_mpc(rig, _model(rig), set_point=0.0)


# ----------------------------------------------------------------------------- modes
@pytest.mark.parametrize(("Ts", "expected"), [(0.05, 1), (0.01, 1), (0.002, 2), (0.001, 3)])
def test_the_mode_rule_counts_the_modes_the_loop_resolves(Ts: float, expected: int) -> None:
    """Every free-hub mode with omega Ts <= 2 pi / 20, at least one. Reference: the
    paper rig's free-hub frequencies of Table I (11.575, 61.420, 171.184, 335.286 rad/s,
    the paper job's N = 8 column), counted here from the printed numbers."""
    printed = np.array([11.575, 61.420, 171.184, 335.286])
    assert max(1, int(np.sum(printed * Ts <= 2 * math.pi / 20))) == expected
    assert rules.predictor_modes(RigSpec.paper(), Ts) == expected


def test_the_paper_job_takes_the_mode_rule() -> None:
    from studies.paper import PaperSetup

    assert PaperSetup(RigSpec.paper()).n_modes == 1
    assert PaperSetup(RigSpec.paper(), Ts=0.002).n_modes == 2
    assert PaperSetup(RigSpec.paper(), predictor_modes=3).n_modes == 3
    with pytest.raises(ValueError, match=r"^Ts: must be a positive sample time"):
        rules.predictor_modes(RigSpec.paper(), -1.0)


# --------------------------------------------------------------------------- weights
def _heavier(rig: RigSpec, c: float) -> RigSpec:
    """Every inertia and the friction times c, the beam's EI times c (its frequencies
    unchanged): the same rig, c times heavier, on the same motor and amplifier."""
    beam, hub = rig.beam, rig.hub
    return rig.replace(
        tip_mass=c * rig.tip_mass,
        beam={"density": c * beam.density, "youngs_modulus": c * beam.youngs_modulus},
        hub={"inertia": c * hub.inertia, "friction": c * hub.friction},
    )


def test_the_move_weight_is_on_the_rigs_scale() -> None:
    """The factor is exactly 1 on the paper's rig (its tunings were designed there) and
    1/10 on the same rig ten times heavier (the voltage scale J omega_1^2 / k_u is ten
    times larger: the same motion costs the same)."""
    paper = RigSpec.paper()
    assert rules.move_weight_factor(paper) == 1.0
    assert rules.move_weight_factor(_heavier(paper, 10.0)) == pytest.approx(0.1, rel=1e-9)
    mpc = make_mpc(paper, _model(paper))
    assert mpc.problem.move_weights.tolist() == list(TUNINGS["balanced"].move_weights)


def test_the_same_tuning_means_the_same_on_a_rig_ten_times_heavier() -> None:
    """A film-less rig and its ten-times-heavier twin (same frequencies, same amplifier),
    on the same horizon: the unconstrained laws differ by exactly the factor 10 in volts
    (their Markov parameters from [y; r] to v_m, rtol 1e-6: the Riccati equations'
    accuracy), and the closed loops move the hub identically (a 1 mrad move with no bound
    active, 1e-9 rad). The derived horizons differ, as they should: the same amplifier
    moves the heavy rig sqrt(10) times slower (the time-optimal move's closed form)."""
    light = RigSpec.from_toml(TORQUE_LINK)
    heavy = _heavier(light, 10.0)
    da, db = make_mpc(light, _model(light)).design, make_mpc(heavy, _model(heavy)).design
    torque = light.first_order_hub.torque_constant * 10.0  # the +-10 V amplifier's
    bangs = [
        rules.time_optimal_move(rules.DESIGN_SET_POINT, r.rigid_inertia, r.first_order_hub.friction,
                                torque)
        for r in (light, heavy)
    ]  # fmt: skip
    # the linear law's settling is the same (the same law in scaled units); the move is not
    assert db.hub_settling_time - bangs[1] == pytest.approx(da.hub_settling_time - bangs[0],
                                                            abs=1e-9)  # fmt: skip
    assert bangs[1] / bangs[0] == pytest.approx(math.sqrt(10.0), rel=0.01)  # B nearly 0
    a, b = make_mpc(light, _model(light), p=200), make_mpc(heavy, _model(heavy), p=200)
    assert b.design.move_weight_factor == pytest.approx(a.design.move_weight_factor / 10, rel=1e-9)
    ka, kb = linear_controller(a), linear_controller(b)
    for k in range(0, 60, 7):
        ma = ka.C[0] @ np.linalg.matrix_power(ka.A, k) @ ka.B
        mb = kb.C[0] @ np.linalg.matrix_power(kb.A, k) @ kb.B
        np.testing.assert_allclose(mb, 10.0 * ma, rtol=1e-6, atol=1e-9 * np.abs(ma).max())
    thetas = []
    for rig, mpc in ((light, a), (heavy, b)):
        plant = LinearPlant(AssumedModesModel(rig, 2))
        plant.reset()
        mpc.reset()
        y, r, theta = np.zeros(2), np.array([1e-3 * rig.hub.encoder_gain, 0.0]), []
        for _ in range(150):
            u = mpc.step(y, r)
            y = plant.step(u, TS)
            theta.append(plant.signals["theta"])
        thetas.append(np.array(theta))
    np.testing.assert_allclose(thetas[1], thetas[0], atol=1e-9)


# ------------------------------------------------------------- no actuator, no sensor
def test_the_rig_without_actuator_or_film_builds_and_settles() -> None:
    """The FLEXGAGE rig (no actuator, no film, an encoder in counts): the default MPC drops
    v_p, prices the predicted tip deflection and keeps the whole tail; on the 4-mode
    reduced process the 57 degree move meets issue 21's targets: settled in the 2 % band,
    overshoot <= 1 %, v_m changing sign at most 3 times in the last second (beyond 1 % of
    its peak: the encoder's one-count dither is 0.1 V), peak tip no larger than the PD
    baseline's."""
    from studies.build import build_run, simulate_run
    from studies.metrics import positioning_metrics
    from studies.run import RunSpec

    rig = RigSpec.from_toml(FLEXGAGE)
    mpc = make_mpc(rig, _model(rig))
    d = mpc.design
    assert d.dropped_inputs == ("v_p",) and d.vibration_output == "predicted tip deflection"
    assert d.terminal_weight == TUNINGS["balanced"].unmeasured_terminal_weight == 1.0
    assert not np.any(np.asarray(mpc.estimator.B)[:, 1])  # v_p moves nothing it predicts
    metrics = {}
    for kind in ("mpc", "pd"):
        run = RunSpec.from_dict(
            {"plant": "reduced", "truth": rig, "controller": {"kind": kind},
             "manoeuvre": {"duration": 5.0}}
        )  # fmt: skip
        traj = simulate_run(build_run(run))
        metrics[kind] = positioning_metrics(traj, run.theta_ref, rig)
        if kind == "mpc":
            v = np.asarray(traj.command_of("v_m"))[-100:]
            big = v[np.abs(v) > 0.01 * np.max(np.abs(traj.command_of("v_m")))]
            assert np.count_nonzero(np.diff(np.sign(big))) <= 3
    m = metrics["mpc"]
    assert math.isfinite(m["settling_time_s"]) and m["overshoot_percent"] <= 1.0
    assert m["peak_tip_deflection_m"] <= metrics["pd"]["peak_tip_deflection_m"]


def test_the_predicted_tip_deflection_is_not_measured() -> None:
    """The filter gives the unmeasured tip deflection 1e6 of its scale as noise: its Kalman
    gain column is below 1e-9 of the encoder's (what the plant's 0 V on v_oc tells it is
    nothing), and the row it predicts is w(L) = 2 q_1 of the uniform beam's first mode
    (phi_1(L) = 2 for the normalised clamped-free mode, docs/reduced_model.md)."""
    rig = RigSpec.paper().replace(sensor=None, actuator=None)
    mpc = make_mpc(rig, _model(rig))
    gain = np.abs(np.asarray(mpc.estimator.gain))
    assert gain[:, 1].max() < 1e-9 * gain[:, 0].max()
    C = np.asarray(mpc.estimator.C)
    names = _model(rig).state_names
    assert C[1, names.index("q_1")] == pytest.approx(2.0, rel=1e-9)
    assert mpc.problem.output_scale[1] == pytest.approx(0.0838 * rig.beam.length, rel=1e-12)


def test_an_input_without_effect_is_dropped() -> None:
    """An input whose full-span step moves the scaled outputs 1e-12 of the other's is
    dropped (NEGLIGIBLE_EFFECT = 1e-9); one of 1e-6 is kept."""
    rig = RigSpec.paper()
    model = _model(rig)
    scales = (np.array([100.0, 400.0]), np.array([0.4, 0.03]))
    assert rules.inputs_without_effect(model, *scales) == []
    for ratio, dropped in ((1e-12, [1]), (1e-6, [])):
        B = np.array(model.B)
        B[:, 1] = ratio * B[:, 0] * scales[0][0] / scales[0][1]
        weak = type(model)(model.A, B, model.C, model.D, model.Ts)
        assert rules.inputs_without_effect(weak, *scales) == dropped


# --------------------------------------------------------------------- terminal cost
def test_the_terminal_weight_reported_is_the_one_used(tmp_path) -> None:
    """Where the tail's steady state is not unique (two actuators, two films, one mode:
    a transmission zero at z = 1) make_mpc builds cost (35) without it, the design says
    so, and the report's design line gives 0, not the tuning's 0.095; given explicitly,
    the error is raised. On the paper's rig the line gives the tuning's 0.095."""
    from studies.kinds.mpc import MPCSettings
    from studies.registry import CONTROLLERS, ControllerContext
    from tests.test_arrays import ARRAY_FILE

    (tmp_path / "array.toml").write_text(ARRAY_FILE)
    rig = RigSpec.from_toml(tmp_path / "array.toml")
    mpc = make_mpc(rig, _model(rig))
    assert mpc.problem.terminal_weight == 0.0 == mpc.design.terminal_weight
    assert "not unique" in mpc.design.terminal_note
    entry, settings = CONTROLLERS["mpc"], MPCSettings()
    line = entry.designed(settings, ControllerContext(rig, AssumedModesModel(rig, 1), TS, settings))
    assert "terminal weight 0 (no terminal cost: the steady state" in line
    with pytest.raises(MPCError, match=r"^terminal_weight: the steady state"):
        make_mpc(rig, _model(rig), terminal_weight=0.095)
    paper = RigSpec.paper()
    line = entry.designed(
        settings, ControllerContext(paper, AssumedModesModel(paper, 1), TS, settings)
    )
    assert "terminal weight 0.095; p = 70 (hub lag 3 J / B" in line
    assert make_mpc(rig, _model(rig, 4)).design.terminal_weight == 0.095  # enough modes
