"""The static (residual-flexibility) correction of the assumed-modes model.

References: the closed-form statics (reduced_model.statics, itself checked against
textbook formulas and the modal series in test_statics.py) and the finite-element truth
linearized about rest (fem_plant.linearization: local cubic elements, no modal
truncation). Each test says which and why its tolerance is what it is.
"""

from __future__ import annotations

import numpy as np
import pytest

from reduced_model import AssumedModesModel, CantileverStatics, LinearPlant
from studies.harness import OpenLoop, simulate

OUTPUTS = ("tip_deflection", "v_oc")


def frequency_response(model: AssumedModesModel, omega: np.ndarray, outputs=OUTPUTS) -> np.ndarray:
    """G(j omega) = C (j omega I - A)^-1 B + D of the continuous model, (n_w, n_y, 2)."""
    a, b, c, d = model.state_space(outputs)
    eye = np.eye(a.shape[0])
    return np.array([c @ np.linalg.solve(1j * w * eye - a, b) + d for w in omega])


@pytest.fixture(scope="module")
def fem_linear(paper_rig):
    """The default FEM (16 elements) linearized, hub clamped and free."""
    pytest.importorskip("exudyn")
    from fem_plant.plant import FemPlant

    fem = FemPlant(paper_rig)
    return {
        "clamped": fem.linearized("clamped", OUTPUTS),
        "free": fem.linearized("free", OUTPUTS),
        "free_theta": fem.linearized("free", (*OUTPUTS, "theta")),
    }


@pytest.mark.parametrize("n_modes", [1, 2, 4])
def test_dc_gains_from_v_p_match_closed_form_and_fem(paper_rig, fem_linear, n_modes):
    # Targets of the issue: v_p -> v_oc and v_p -> tip deflection (clamped hub) within
    # 0.5 % of the closed form and of the FEM's static response, for N = 1, 2, 4. The
    # gain is read from the corrected state space itself: its frequency response at
    # 1e-4 rad/s (free hub: the steady state of a constant v_p is the clamped one, the
    # pair being self-equilibrated). The FEM's K^-1 B with cubic Hermite elements is exact
    # for the pair's piecewise-constant curvature (measured 4e-11 from the closed form).
    exact = CantileverStatics(paper_rig).response(OUTPUTS)
    fem = fem_linear["clamped"].static_gain()[:, 1]
    np.testing.assert_allclose(fem, exact, rtol=1e-8)
    corrected = frequency_response(
        AssumedModesModel(paper_rig, n_modes, static_correction=True), np.array([1e-4])
    )[0, :, 1]
    np.testing.assert_allclose(corrected.imag, 0.0, atol=1e-6 * np.abs(exact).max())
    np.testing.assert_allclose(corrected.real, exact, rtol=5e-3)
    np.testing.assert_allclose(corrected.real, fem, rtol=5e-3)
    assert np.max(np.abs(corrected.real / exact - 1.0)) < 1e-6  # measured ~1e-9
    # Without the correction the sensor's gain is 12-30 % low (the check can fail).
    plain = frequency_response(AssumedModesModel(paper_rig, n_modes), np.array([1e-4]))[0, :, 1]
    assert abs(plain.real[1] / exact[1] - 1.0) > 0.1


def test_static_gains_of_every_load_match_the_closed_form(paper_rig):
    # static_response of the corrected model is the closed form for every load (by
    # construction) while the kept modes alone are not; and the same with a tip mass and
    # a hub radius (the tip mass couples the modes in M, not in K).
    rig = paper_rig.replace(
        tip_mass=0.02, hub={"radius": 0.03}, actuator={"start": 0.04}, sensor={"start": 0.04}
    )
    for load in ("v_p", "hub_acceleration", "tip_force"):
        exact = CantileverStatics(rig).response(OUTPUTS, load)
        for n in (1, 2, 4):
            corrected = AssumedModesModel(rig, n, static_correction=True)
            np.testing.assert_allclose(corrected.static_response(OUTPUTS, load), exact, rtol=1e-10)
        plain = AssumedModesModel(rig, 1).static_response(OUTPUTS, load)
        assert np.max(np.abs(plain / exact - 1.0)) > 1e-3


@pytest.mark.parametrize("damping", ["modal", "stiffness"])
def test_the_dynamics_and_frequencies_are_unchanged(paper_rig, damping):
    # The correction only adds output terms: A, B and the frequencies are identical.
    plain = AssumedModesModel(paper_rig, 3, damping=damping)
    corrected = AssumedModesModel(paper_rig, 3, damping=damping, static_correction=True)
    for hub in ("free", "clamped"):
        np.testing.assert_array_equal(
            corrected.natural_frequencies(hub), plain.natural_frequencies(hub)
        )
    a0, b0, c0, d0 = plain.state_space()
    a1, b1, c1, d1 = corrected.state_space()
    np.testing.assert_array_equal(a1, a0)
    np.testing.assert_array_equal(b1, b0)
    np.testing.assert_array_equal(d0, 0.0)
    assert np.all(c1[0] == c0[0]) and np.all(d1[0] == 0.0)  # v_theta: no static error
    assert d1[1, 1] != 0.0 and d1[1, 0] != 0.0  # v_oc: feedthrough from both inputs


def test_inertia_relief_of_the_free_hub(paper_rig, fem_linear):
    # The free hub's quasi-static response: at a frequency far below the first flexible
    # mode the hub accelerates with theta'' = -omega^2 theta and the flexible outputs follow
    # quasi-statically with the clamped-frame flexibility under the d'Alembert load
    # (inertia relief). Output over hub acceleration (both from the same run, column v_m)
    # tends to the closed form; at 0.1 rad/s the dynamic remainder is 1.05e-4 (measured,
    # ~ (omega / omega_1)^2 times the modal participation), so 3e-4. The linearized FEM
    # (its lowest frequency usable: its rigid mode carries a numerical stiffness near
    # 5e-3 rad/s) and the corrected models agree; the uncorrected 1-mode sensor is 1 % off.
    omega = np.array([0.1])
    exact = CantileverStatics(paper_rig).response(OUTPUTS, "hub_acceleration")
    outputs = (*OUTPUTS, "theta")

    def per_acceleration(g: np.ndarray) -> np.ndarray:
        return np.abs(g[:2, 0] / (-(omega[0] ** 2) * g[2, 0]))

    fem = fem_linear["free_theta"]
    np.testing.assert_allclose(
        per_acceleration(fem.frequency_response(omega)[0]), np.abs(exact), rtol=3e-4
    )
    for n in (1, 2, 4):
        model = AssumedModesModel(paper_rig, n, static_correction=True)
        g = frequency_response(model, omega, outputs)[0]
        np.testing.assert_allclose(per_acceleration(g), np.abs(exact), rtol=3e-4)
    plain = frequency_response(AssumedModesModel(paper_rig, 1), omega, outputs)[0]
    assert abs(per_acceleration(plain)[1] / abs(exact[1]) - 1.0) > 5e-3


@pytest.mark.parametrize("n_modes", [1, 2, 4])
def test_frequency_response_below_the_first_truncated_mode_is_closer_to_the_fem(
    paper_rig, fem_linear, n_modes
):
    # Reference: the linearized FEM (free hub), against models with the FEM's damping
    # (stiffness-proportional, G7) so that only the truncation differs. Over 0.1 rad/s to
    # half the first truncated free-hub mode, the median relative error of each of the
    # four channels falls by more than 10x with the correction (measured 40x to 400x,
    # docs/reduced_model.md) and stays below 0.5 %.
    omega_next = AssumedModesModel(paper_rig, n_modes + 1).natural_frequencies()[n_modes]
    omega = np.logspace(-1, np.log10(0.5 * omega_next), 120)
    ref = fem_linear["free"].frequency_response(omega)
    errors = {}
    for corrected in (False, True):
        model = AssumedModesModel(
            paper_rig, n_modes, damping="stiffness", static_correction=corrected
        )
        errors[corrected] = np.median(
            np.abs(frequency_response(model, omega) - ref) / np.abs(ref), axis=0
        )
    assert np.all(errors[True] < 0.1 * errors[False]), errors
    assert np.all(errors[True] < 5e-3), errors


def test_discrete_model_carries_the_previous_input_and_matches_the_harness(paper_rig):
    # C3: y_k is read at t_k, before u_k acts, so the continuous feedthrough D u appears in
    # the sample as D u_{k-1}. The corrected DiscreteModel carries u_{k-1} in its state
    # (D_z = 0); run against the continuous LinearPlant stepped by the harness with a
    # random input (8 substeps per sample, so the plant's own ZOH is exercised) it must
    # give the harness's measurements to rounding.
    model = AssumedModesModel(paper_rig, 2, static_correction=True)
    dm = model.discretize(0.01)
    assert dm.n_states == model.n_states + 2
    assert dm.state_names[-2:] == ("v_m_prev", "v_p_prev")
    np.testing.assert_array_equal(dm.D, 0.0)
    rng = np.random.default_rng(3)
    inputs = rng.uniform([-50.0, -200.0], [50.0, 200.0], size=(100, 2))
    run = simulate(
        LinearPlant(model),
        OpenLoop(lambda t: inputs[round(t / 0.01)], 0.01),
        [0.0, 0.0],
        duration=1.0,
        Ts=0.01,
        substeps=8,
    )
    z = np.zeros(dm.n_states)
    predicted = []
    for u in run.command:
        predicted.append(dm.C @ z)
        z = dm.A @ z + dm.B @ u
    predicted = np.array(predicted)
    scale = np.abs(run.measurement).max(axis=0)
    np.testing.assert_allclose(predicted, run.measurement, rtol=0, atol=1e-9 * scale.max())
    assert abs(run.measurement[:, 1]).max() > 1e-3  # v_oc did move
    # Without the correction nothing changes: no extra states.
    assert AssumedModesModel(paper_rig, 2).discretize(0.01).n_states == 6


def test_linear_plant_reads_the_feedthrough_of_the_input_just_held(paper_rig):
    # A constant 200 V on the actuator: right after the first step the corrected plant's
    # v_oc already holds the truncated modes' static part (they respond at once), and after
    # the transient its mean is the closed form (the uncorrected 1-mode process is 30 %
    # off). 1e-3: residual vibration of the lightly damped first mode in the averaged window.
    exact = 200.0 * CantileverStatics(paper_rig).response(("v_oc",))[0]
    for corrected, tolerance in ((True, 1e-3), (False, None)):
        plant = LinearPlant(AssumedModesModel(paper_rig, 1, static_correction=corrected))
        values = [plant.step([0.0, 200.0], 0.01)[1] for _ in range(600)]
        mean = np.mean(values[-200:])
        if tolerance:
            assert mean == pytest.approx(exact, rel=tolerance)
            assert plant.signals["v_oc"] == values[-1]
        else:
            assert abs(mean / exact - 1.0) > 0.25
    plant.reset()
    assert plant.signals["v_oc"] == 0.0 and plant.signals["tip_deflection"] == 0.0


def test_mpc_takes_the_corrected_predictor_and_positions_the_hub(paper_rig):
    # The controller requires D = 0; the corrected discrete model gives it. The paper's
    # MPC on a 1-mode corrected predictor, on the corrected 4-mode process: the move to
    # 57 degrees settles within the 2 % band in 2 s (measured 1.25 s; the uncorrected pair
    # 1.21 s).
    from studies.controllers import make_mpc
    from studies.metrics import positioning_metrics

    amp = paper_rig.amplifier
    predictor = AssumedModesModel(paper_rig, 1, static_correction=True).discretize(0.01)
    mpc = make_mpc(paper_rig, predictor, p=70, m=5)
    process = LinearPlant(AssumedModesModel(paper_rig, 4, static_correction=True))
    set_point = np.radians(57.0)
    run = simulate(process, mpc, [paper_rig.hub.encoder_gain * set_point, 0.0], 2.0, 0.01)
    assert run.error is None
    metrics = positioning_metrics(run, set_point, amp)
    assert metrics["settling_time_s"] < 2.0
    assert metrics["bound_violations"] == 0


def test_bad_static_correction_argument(paper_rig):
    with pytest.raises(TypeError, match="static_correction"):
        AssumedModesModel(paper_rig, 1, static_correction="yes")  # type: ignore[arg-type]
    model = AssumedModesModel(paper_rig, 1, static_correction=True)
    with pytest.raises(ValueError, match="load must be one of"):
        model.static_response(load="gravity")
    with pytest.raises(ValueError, match="outputs: 'theta' has no static response"):
        model.static_response(("theta",))
    assert "static_correction=True" in repr(model)


def test_corrected_predictor_on_the_fem_predicts_the_sensor_better(paper_rig):
    # The paper's MPC on the FEM truth with the 1-mode predictor, corrected or not, 5 s
    # each (about 0.5 s of wall time; benchmarks/bench_corrected_predictor.py prints the
    # full table). The corrected
    # predictor's one-step prediction error of v_oc must be smaller (measured 0.096 vs
    # 0.59 mV RMS with the default, balanced, tuning; 0.10 vs 0.42 mV with the robust one;
    # 0.19 vs 0.37 mV with the defaults before issue 13). The residual vibration (RMS of
    # the last second) is small either way (measured 0.18 vs 0.67 um; robust tuning 0.015
    # vs 0.012 um; 3.1 vs 7.3 um before), so only its bounds are asserted.
    pytest.importorskip("exudyn")
    from fem_plant.plant import FemPlant
    from studies.controllers import make_mpc
    from studies.metrics import positioning_metrics

    amp = paper_rig.amplifier
    set_point = np.radians(57.0)
    results = {}
    for corrected in (False, True):
        predictor = AssumedModesModel(paper_rig, 1, static_correction=corrected).discretize(0.01)
        mpc = make_mpc(paper_rig, predictor, p=70, m=5)
        run = simulate(
            FemPlant(paper_rig), mpc, [paper_rig.hub.encoder_gain * set_point, 0.0], 5.0, 0.01
        )
        assert run.error is None
        err = run.record["predicted_outputs"][:-1, 0, 1] - run.measurement[1:, 1]
        results[corrected] = (
            np.sqrt(np.mean(err**2)),
            positioning_metrics(run, set_point, amp)["residual_vibration_m"],
        )
    assert results[True][0] < 0.7 * results[False][0]
    assert results[True][1] < 1e-6 and results[False][1] < 2e-6


def test_frequency_response_with_tip_mass_and_hub_radius(paper_rig):
    # The same comparison on a rig whose tip mass couples the modes in M (so the truncated
    # modes also load the kept ones through the tip: the -m_tip phi_k(L) q_k'' terms) and
    # whose beam root is off the axis. Reference: that rig's FEM (32 elements) linearized.
    # The gain is smaller than without a tip mass (the clamped-free modes are no longer the
    # system's own; measured 10x to 80x) and the corrected error stays below 0.5 %
    # (measured <= 0.30 %).
    pytest.importorskip("exudyn")
    from fem_plant.plant import FemPlant

    rig = paper_rig.replace(
        tip_mass=0.05, hub={"radius": 0.03}, actuator={"start": 0.04}, sensor={"start": 0.04}
    )
    fem = FemPlant(rig, n_elements=32).linearized("free", OUTPUTS)
    for n_modes in (1, 2):
        omega_next = AssumedModesModel(rig, n_modes + 1).natural_frequencies()[n_modes]
        omega = np.logspace(-1, np.log10(0.5 * omega_next), 120)
        ref = fem.frequency_response(omega)
        errors = {}
        for corrected in (False, True):
            model = AssumedModesModel(
                rig, n_modes, damping="stiffness", static_correction=corrected
            )
            g = frequency_response(model, omega)
            errors[corrected] = np.median(np.abs(g - ref) / np.abs(ref), axis=0)
        assert np.all(errors[True] < 0.2 * errors[False]), errors
        assert np.all(errors[True] < 5e-3), errors
