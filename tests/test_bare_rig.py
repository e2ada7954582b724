"""Rigs without films (a bare beam): the rig, the mesh, the reduced model and both plants.

The rule (RigSpec's docstring): without an actuator ``v_p`` is accepted, clipped and
reported but has no effect; without a sensor ``v_oc`` reads 0 V and the model's sensor row
is zero. Every film validation still applies to the films a rig has.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_plant.mesh import beam_breakpoints, beam_mesh, minimum_elements
from fem_plant.rig import RigSpec, RigSpecError
from reduced_model import AssumedModesModel, LinearPlant


@pytest.fixture(scope="module")
def bare(paper_rig) -> RigSpec:
    return paper_rig.replace(actuator=None, sensor=None)


def test_rig_without_films_is_valid_and_round_trips(tmp_path, paper_rig, bare):
    assert not bare.has_actuator and not bare.has_sensor
    assert bare.actuator_moment_per_volt == 0.0 and bare.sensor_volts_per_radian == 0.0
    assert paper_rig.has_actuator and paper_rig.has_sensor
    path = tmp_path / "bare.toml"
    bare.to_toml(path)
    assert 'sensor = "none"' in path.read_text() and "[sensor]" not in path.read_text()
    assert RigSpec.from_toml(path) == bare
    assert bare.to_dict()["sensor"] is None
    one = tmp_path / "one.toml"
    one.write_text('base = "paper"\nactuator = "none"\n')
    only_sensor = RigSpec.from_toml(one)
    assert only_sensor.actuator is None and only_sensor.sensor == paper_rig.sensor
    # Adding a film back needs the whole film; a partial one names what is missing.
    assert bare.replace(sensor=paper_rig.sensor.to_dict()).sensor == paper_rig.sensor
    with pytest.raises(RigSpecError, match=r"^sensor: the rig has no sensor.*missing"):
        bare.replace(sensor={"d31": 1e-11})
    with pytest.raises(RigSpecError, match=r'^sensor: must be a PiezoFilmSpec or None \("none"'):
        paper_rig.replace(sensor="absent")


def test_film_validation_still_applies_to_the_film_a_rig_has(paper_rig):
    only_actuator = paper_rig.replace(sensor=None)
    with pytest.raises(RigSpecError, match=r"^actuator\.length"):
        only_actuator.replace(actuator={"length": 1.2})
    with pytest.raises(RigSpecError, match=r"^actuator\.start"):
        only_actuator.replace(hub={"radius": 0.05})
    # The missing sensor no longer constrains the hub radius.
    moved = only_actuator.replace(hub={"radius": 0.05}, actuator={"start": 0.06})
    assert moved.hub.radius == 0.05


def test_mesh_of_a_bare_beam(paper_rig, bare):
    np.testing.assert_array_equal(beam_breakpoints(bare), [0.0, 1.0])
    assert minimum_elements(bare) == 1
    np.testing.assert_allclose(beam_mesh(bare, 4), [0.0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(
        beam_breakpoints(paper_rig.replace(sensor=None)), [0.0, 0.02, 0.17, 1.0]
    )


@pytest.mark.parametrize("corrected", [False, True])
def test_reduced_model_follows_the_rule(paper_rig, bare, corrected):
    model = AssumedModesModel(bare, 3, static_correction=corrected)
    np.testing.assert_array_equal(model.F[:, 1], 0.0)
    np.testing.assert_array_equal(model.C[1], 0.0)
    np.testing.assert_array_equal(model.D[1], 0.0)
    if corrected:  # the tip deflection still has its (inertia-relief) correction
        _, d = model.output_maps(("tip_deflection",))
        assert d[0, 0] != 0.0 and d[0, 1] == 0.0
    plant = LinearPlant(model)
    y = plant.step([10.0, 150.0], 0.01)
    assert y[1] == 0.0 and plant.signals["v_oc"] == 0.0 and plant.signals["v_p"] == 150.0
    reference = LinearPlant(model)
    reference.step([10.0, 0.0], 0.01)
    assert plant.signals["tip_deflection"] == reference.signals["tip_deflection"]
    # The clamped frequencies do not depend on the films (G3: massless films).
    np.testing.assert_array_equal(
        model.natural_frequencies("clamped"),
        AssumedModesModel(paper_rig, 3).natural_frequencies("clamped"),
    )


def test_fem_plant_follows_the_rule(bare):
    pytest.importorskip("exudyn")
    from fem_plant.plant import FemPlant

    plant = FemPlant(bare, n_elements=8)
    assert "slope_difference" not in plant.signals
    quiet = FemPlant(bare, n_elements=8)
    for _ in range(20):
        y = plant.step([20.0, 200.0], 0.01)
        quiet.step([20.0, 0.0], 0.01)
    assert y[1] == 0.0 and plant.signals["v_oc"] == 0.0 and plant.signals["v_p"] == 200.0
    assert plant.signals == {**quiet.signals, "v_p": 200.0}  # v_p has no effect
    assert plant.signals["tip_deflection"] < 0.0  # the beam does bend under the motor
    # Reference: the 4-mode reduced model of the same bare rig (stiffness damping), as for
    # the paper's rig (test_small_motor_step_matches_four_mode_reduced_model); 1 V, 1 s.
    fem = FemPlant(bare, n_elements=16)
    reduced = LinearPlant(AssumedModesModel(bare, 4, damping="stiffness"))
    rows = []
    for _ in range(100):
        fem.step([1.0, 0.0], 0.01)
        reduced.step([1.0, 0.0], 0.01)
        rows.append([fem.signals["tip_deflection"], reduced.signals["tip_deflection"]])
    r = np.array(rows)
    assert np.sqrt(np.mean((r[:, 0] - r[:, 1]) ** 2)) < 5e-3 * np.sqrt(np.mean(r[:, 1] ** 2))
    lin = fem.linearized("clamped", ("v_oc", "tip_deflection"))
    np.testing.assert_array_equal(lin.static_gain()[0], 0.0)


# ---------------------------------------------------------------------- controllers (issue 20)
#: The rigs as they are built: no film, one film, no viscous friction (issue 20, item 1).
RIG_VARIANTS = {
    "bare": {"sensor": None, "actuator": None},
    "sensor only": {"actuator": None},
    "actuator only": {"sensor": None},
    "frictionless": {"hub": {"friction": 0.0}},
}


@pytest.mark.parametrize("variant", list(RIG_VARIANTS))
def test_the_mpc_runs_on_every_rig_as_built(paper_rig, variant):
    """make_mpc on each rig (it used to refuse a rig without a sensor with
    ``measurement_noise_std: must be > 0``, one without an actuator with a singular
    terminal steady state), closed loop on the rig's 4-mode process: the hub reaches the
    set point (the paper's rig: within 1 % at 1.5 s)."""
    from studies.build import build_run, simulate_run
    from studies.run import RunSpec

    rig = paper_rig.replace(**RIG_VARIANTS[variant])
    run = RunSpec.from_dict(
        {"plant": "reduced", "truth": rig, "predictor": {"tip_mass": rig.tip_mass},
         "manoeuvre": {"duration": 3.0}}
    )  # fmt: skip
    traj = simulate_run(build_run(run))
    assert traj.error is None
    theta = traj.theta
    assert np.all(np.isfinite(theta))
    assert abs(theta[-1] - run.theta_ref) < 0.05 * run.theta_ref
    if not rig.has_actuator:
        np.testing.assert_array_equal(traj.command_of("v_p"), 0.0)  # nothing to move


def test_without_a_sensor_the_mpc_learns_nothing_from_v_oc(paper_rig):
    """The v_oc of a sensor-less rig is kept (the plants' y has it) at a scale and noise
    level of its own (SILENT_OUTPUT_SCALE). Reference: the Kalman gain's column for an
    output whose row of C is zero is P C_j^T / R_j = 0, and the zero row adds nothing to
    the QP; so a v_oc of 0.3 V (any value within the measurement limit) moves nothing."""
    from studies.controllers import SILENT_OUTPUT_SCALE, make_mpc

    rig = paper_rig.replace(sensor=None)
    model = AssumedModesModel(rig, 1).discretize(0.01)
    a, b = make_mpc(rig, model), make_mpc(rig, model)
    r = np.array([0.4, 0.0])
    for k in range(5):
        y = np.array([0.01 * k, 0.0])
        np.testing.assert_array_equal(a.step(y, r), b.step(y + np.array([0.0, 0.3]), r))
    assert SILENT_OUTPUT_SCALE > 0


def test_the_terminal_cost_leaves_out_what_the_rig_lacks(paper_rig):
    """mpc.terminal on the no-actuator model (a zero column of B) is the single-input
    problem's tail, embedded: the same numbers in the kept coordinates, zeros for v_p."""
    from mpc.terminal import terminal_cost

    model = AssumedModesModel(paper_rig.replace(actuator=None), 1).discretize(0.01)
    A, B, C = np.asarray(model.A), np.asarray(model.B), np.asarray(model.C)
    n = A.shape[0]
    args = (np.ones(2), np.array([0.6, 0.3]), np.array([100.0, 400.0]), np.array([0.4, 0.03]))
    full = terminal_cost(A, B, C, n, *args)
    one = terminal_cost(A, B[:, :1], C, n, args[0], args[1][:1], args[2][:1], args[3])
    kept = [*range(n), n]
    np.testing.assert_array_equal(full.P_tail[np.ix_(kept, kept)], one.P_tail)
    np.testing.assert_array_equal(full.P_tail[n + 1], 0.0)
    np.testing.assert_array_equal(full.target_u[1], 0.0)
    np.testing.assert_array_equal(full.target_u[:1], one.target_u)
    # one input, two outputs that read: the least-squares steady state is exact here (the
    # sensor reads 0 at rest): C x_ss = r for r = [v, 0]
    r = np.array([0.3, 0.0])
    np.testing.assert_allclose(C @ (one.target_x @ r), r, atol=1e-12)


def test_the_pi_on_a_frictionless_hub_is_a_clear_error(paper_rig):
    from fem_plant.errors import InputError
    from studies.controllers import make_pi

    with pytest.raises(InputError, match=r"^hub\.friction: the PI baseline's symmetric-opt"):
        make_pi(paper_rig.replace(hub={"friction": 0.0}), 0.01)


def test_zero_viscous_friction_in_the_reduced_model_and_the_fem(paper_rig):
    """B_m = 0 is physical (a hub on air bearings, a torque-driven rig): the reduced model's
    hub row then conserves angular momentum, M[0, :] q' = k_u v_m t exactly (no other
    torque about the axis), and the FEM's hub angle follows the 4-mode model's (1 %)."""
    pytest.importorskip("exudyn")
    from fem_plant.plant import FemPlant

    rig = paper_rig.replace(hub={"friction": 0.0})
    model = AssumedModesModel(rig, 4, damping="stiffness")
    plant = LinearPlant(model)
    fem = FemPlant(rig, n_elements=16)
    rows = []
    for _ in range(50):
        plant.step([2.0, 0.0], 0.01)
        fem.step([2.0, 0.0], 0.01)
        rows.append([fem.signals["theta"], plant.signals["theta"]])
    n = model.M.shape[0]
    q_rate = plant.x[n : 2 * n]
    momentum = float(model.M[0] @ q_rate)
    np.testing.assert_allclose(momentum, rig.hub.torque_constant * 2.0 * 0.5, rtol=1e-9)
    r = np.array(rows)
    assert np.sqrt(np.mean((r[:, 0] - r[:, 1]) ** 2)) < 1e-2 * np.sqrt(np.mean(r[:, 1] ** 2))


@pytest.mark.parametrize("variant", list(RIG_VARIANTS))
def test_the_lqr_baseline_on_every_rig_as_built(paper_rig, variant):
    """The LQR is the terminal cost's law (studies.kinds.lqr): it runs where the tail's
    steady state is unique. Since issue 21 that is every variant: on a rig with an actuator
    but no sensor the MPC's cost prices the predicted tip deflection
    (studies.mpc_design.vibration_output), which reads v_p's static bending, so v_p's
    steady state is pinned (before, it was free at rest and the LQR was refused)."""
    from studies.build import build_run, simulate_run
    from studies.run import RunSpec

    rig = paper_rig.replace(**RIG_VARIANTS[variant])
    # With an actuator (and no sensor) the law acts as on the paper's rig, whose clipped
    # LQR settles in 4.75 s (docs/controller.md, "The LQR baseline"): a longer run.
    duration = 6.0 if variant == "actuator only" else 3.0
    run = RunSpec.from_dict(
        {"plant": "reduced", "truth": rig, "controller": {"kind": "lqr"},
         "manoeuvre": {"duration": duration}}
    )  # fmt: skip
    traj = simulate_run(build_run(run))
    assert traj.error is None and abs(traj.theta[-1] - run.theta_ref) < 0.02 * run.theta_ref
