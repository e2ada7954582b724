"""The assumed-modes model (Appendix B with docs/modeling.md E1-E3), its state space and plant."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from fem_plant.rig import RigSpec
from reduced_model import AssumedModesModel, DiscreteModel, LinearPlant


def _moment_pair_closed_form(rig: RigSpec, v_p: float) -> tuple[float, float]:
    """Clamped cantilever under the G3 moment pair: uniform curvature on the patch only.

    Returns the tip deflection w(L) (m) and the sensor voltage (V) from the slope
    difference across the sensor patch (which here contains the whole actuator patch).
    """
    act, beam = rig.actuator, rig.beam
    kappa = -act.face_sign * rig.actuator_moment_per_volt * v_p / beam.bending_stiffness
    r = rig.hub.radius
    tip = kappa * act.length * (r + beam.length - 0.5 * (act.start + act.end))
    slope_difference = kappa * act.length
    v_oc = -rig.sensor.face_sign * rig.sensor_volts_per_radian * slope_difference
    return tip, v_oc


@pytest.mark.parametrize("n_modes", [1, 4, 10])
@pytest.mark.parametrize("tip_mass", [0.0, 0.05])
def test_mass_and_stiffness_structure(paper_rig: RigSpec, n_modes: int, tip_mass: float) -> None:
    model = AssumedModesModel(paper_rig.replace(tip_mass=tip_mass), n_modes)
    m, k = model.M, model.K
    assert m.shape == k.shape == model.H.shape == (n_modes + 1,) * 2
    np.testing.assert_array_equal(m, m.T)
    assert np.linalg.eigvalsh(m).min() > 0.0  # positive definite
    eig_k = np.linalg.eigvalsh(k)
    scale = eig_k.max()
    assert np.sum(np.abs(eig_k) <= 1e-12 * scale) == 1  # exactly one zero: the rigid mode
    assert eig_k.min() >= -1e-12 * scale
    # A tip mass couples the modes (M not diagonal in q); without it M_qq is diagonal.
    off = m[1:, 1:] - np.diag(np.diag(m[1:, 1:]))
    assert (np.abs(off).max() > 0) == (tip_mass > 0 and n_modes > 1)


def test_mass_matrix_entries_against_closed_forms(paper_rig: RigSpec) -> None:
    # E1: M[0, i] = rho A int x phi_i = rho A 2/beta_i^2; M[0, 0] = J_h + rho A L^3/3;
    # M[i, i] = rho A L; K[i, i] = EI beta_i^4 L, so K_ii/M_ii is (15) squared.
    model = AssumedModesModel(paper_rig, 4)
    rho_a = paper_rig.beam.mass_per_length
    beta = model.modes.beta
    assert model.M[0, 0] == pytest.approx(0.14 + rho_a / 3.0, rel=1e-14)
    np.testing.assert_allclose(model.M[0, 1:], 2.0 * rho_a / beta**2, rtol=1e-13)
    np.testing.assert_allclose(np.diag(model.M)[1:], rho_a, rtol=1e-14)
    omega = np.sqrt(np.diag(model.K)[1:] / np.diag(model.M)[1:])
    np.testing.assert_allclose(omega, [9.749, 61.10, 171.07, 335.2], rtol=2e-4)
    # E2: H[i, i] = 2 zeta m_ii omega_i with each mode's own omega_i.
    np.testing.assert_allclose(np.diag(model.H)[1:], 2 * 0.01 * rho_a * omega, rtol=1e-13)
    assert model.H[0, 0] == 0.95
    # (30) and E3: f_S is (N+1) x 2 with k_u alone in the hub row.
    assert model.F.shape == (5, 2)
    np.testing.assert_array_equal(model.F[0], [0.06, 0.0])
    np.testing.assert_array_equal(model.F[1:, 0], 0.0)


def test_free_hub_first_frequency_exact_and_paper_coupling(paper_rig: RigSpec) -> None:
    # docs/modeling.md E1: 11.575 rad/s with the correct term, about 14.45 with the printed one.
    exact = AssumedModesModel(paper_rig, 4).natural_frequencies()
    paper = AssumedModesModel(paper_rig, 4, coupling="paper").natural_frequencies()
    assert exact[0] == pytest.approx(11.575, abs=1e-3)
    assert paper[0] == pytest.approx(14.45, abs=0.01)
    assert paper[0] / exact[0] == pytest.approx(1.25, abs=0.01)  # "about 25 % higher"


def test_free_hub_frequencies_converge_with_modes(paper_rig: RigSpec) -> None:
    # Rayleigh-Ritz with nested mode sets: each frequency can only fall as N grows.
    freqs = [AssumedModesModel(paper_rig, n).natural_frequencies() for n in range(1, 9)]
    for n in range(1, 8):
        k = len(freqs[n - 1])
        assert np.all(freqs[n][:k] <= freqs[n - 1][:k] * (1 + 1e-12))
    assert abs(freqs[7][0] / freqs[3][0] - 1.0) < 1e-4  # < 0.01 % between N = 4 and 8
    # The free-hub modes lie above the clamped ones (E5: the hub is not clamped).
    clamped = AssumedModesModel(paper_rig, 8).natural_frequencies("clamped")
    assert np.all(freqs[7] > clamped)


def test_clamped_frequencies_do_not_depend_on_the_coupling(paper_rig: RigSpec) -> None:
    a = AssumedModesModel(paper_rig, 6).natural_frequencies("clamped")
    b = AssumedModesModel(paper_rig, 6, coupling="paper").natural_frequencies("clamped")
    np.testing.assert_allclose(a, b, rtol=1e-13)


def test_clamped_frequencies_with_tip_mass_match_the_exact_frequency_equation(
    paper_rig: RigSpec,
) -> None:
    # Independent reference: the cantilever with a tip point mass mu = m_tip/(rho A L)
    # has 1 + cos z cosh z + mu z (cos z sinh z - sin z cosh z) = 0 (z = lambda L).
    # Divided by cosh z to stay finite. The Ritz estimate with 8 modes is an upper bound;
    # 0.2 % covers the truncation at the 4th mode.
    mu = 0.1
    rig = paper_rig.replace(tip_mass=mu * paper_rig.beam.mass)
    beam = rig.beam

    def equation(z: float) -> float:
        return 1 / np.cosh(z) + np.cos(z) + mu * z * (np.cos(z) * np.tanh(z) - np.sin(z))

    grid = np.linspace(0.1, 14.0, 3000)
    vals = np.array([equation(z) for z in grid])
    roots = [
        brentq(equation, grid[i], grid[i + 1])
        for i in range(len(grid) - 1)
        if vals[i] * vals[i + 1] < 0
    ][:4]
    exact = (
        np.sqrt(beam.bending_stiffness / beam.mass_per_length)
        * (np.array(roots) / beam.length) ** 2
    )
    model = AssumedModesModel(rig, 8).natural_frequencies("clamped")[:4]
    assert np.all(model >= exact * (1 - 1e-10))
    np.testing.assert_allclose(model, exact, rtol=2e-3)


def test_static_actuator_tip_deflection_matches_moment_pair(paper_rig: RigSpec) -> None:
    # G3 closed form: uniform curvature c_a v_p / EI on the patch; docs/modeling.md R: 7.44 mm
    # at 200 V. 0.5 % for N = 8 (the modal series of a deflection converges fast).
    tip_cf, _ = _moment_pair_closed_form(paper_rig, 200.0)
    assert abs(tip_cf) == pytest.approx(7.44e-3, abs=5e-6)
    model = AssumedModesModel(paper_rig, 8)
    q = model.static_deflection(200.0)
    assert model.modes.tip() @ q == pytest.approx(tip_cf, rel=5e-3)
    # The same through the state space: steady state of A x + B u = 0 with theta held.
    a, b, c, _ = model.state_space(("tip_deflection",))
    n1 = model.n_modes + 1
    x_q = np.linalg.solve(model.K[1:, 1:], model.F[1:, 1] * 200.0)
    x = np.zeros(2 * n1)
    x[1:n1] = x_q
    np.testing.assert_allclose((a @ x + b @ [0.0, 200.0])[n1 + 1 :], 0.0, atol=1e-9)
    assert (c @ x)[0] == pytest.approx(tip_cf, rel=5e-3)


def test_static_sensor_voltage(paper_rig: RigSpec) -> None:
    # (1) The model's v_oc is the sensor coefficient times the slope difference of its
    # own static shape (G4) - exact. (2) It approaches the closed form, slowly: the modal
    # series of a slope difference converges like 1/N (measured: -3.6 % at N = 8,
    # -4.6 % at 16, -1.9 % at 32, -0.97 % at 64).
    _, voc_cf = _moment_pair_closed_form(paper_rig, 200.0)
    errors = {}
    for n in (8, 16, 32, 64):
        model = AssumedModesModel(paper_rig, n)
        q = model.static_deflection(200.0)
        sensor = paper_rig.sensor
        s = np.array([sensor.start, sensor.end]) - paper_rig.hub.radius
        slopes = model.modes.shapes(s, derivative=1) @ q
        own = -sensor.face_sign * paper_rig.sensor_volts_per_radian * (slopes[1] - slopes[0])
        v_oc = model.output_matrix(("v_oc",))[0, 1 : n + 1] @ q
        assert v_oc == pytest.approx(own, rel=1e-12)
        errors[n] = v_oc / voc_cf - 1.0
    assert abs(errors[64]) < abs(errors[32]) < abs(errors[16])
    assert abs(errors[64]) < 0.011
    assert abs(errors[8]) < 0.05


def test_undamped_model_conserves_energy(paper_rig: RigSpec) -> None:
    # No friction, zero damping: every eigenvalue of A on the imaginary axis.
    rig = paper_rig.replace(damping_ratio=0.0, hub={"friction": 0.0})
    for damping in ("modal", "stiffness"):
        a, *_ = AssumedModesModel(rig, 6, damping=damping).state_space()
        eig = np.linalg.eigvals(a)
        assert np.max(np.abs(eig.real)) < 1e-9 * np.max(np.abs(eig))


def test_damping_models_give_the_stated_modal_damping(paper_rig: RigSpec) -> None:
    # Damping ratios of the clamped modes from the eigenvalues of the clamped system.
    def clamped_zetas(model: AssumedModesModel) -> tuple[np.ndarray, np.ndarray]:
        m, h, k = (x[1:, 1:] for x in (model.M, model.H, model.K))
        n = m.shape[0]
        a = np.block(
            [[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(m, k), -np.linalg.solve(m, h)]]
        )
        lam = np.linalg.eigvals(a)
        lam = lam[lam.imag > 0]
        lam = lam[np.argsort(np.abs(lam))]
        return np.abs(lam), -lam.real / np.abs(lam)

    omega, zeta = clamped_zetas(AssumedModesModel(paper_rig, 4, damping="modal"))
    np.testing.assert_allclose(zeta, 0.01, rtol=1e-9)
    omega, zeta = clamped_zetas(AssumedModesModel(paper_rig, 4, damping="stiffness"))
    np.testing.assert_allclose(zeta, 0.01 * omega / omega[0], rtol=1e-9)  # G7


def test_zoh_discretization_equals_scipy(paper_rig: RigSpec) -> None:
    model = AssumedModesModel(paper_rig, 4)
    a, b, c, d = model.state_space()
    dm = model.discretize(0.01)
    ad, bd, cd, _, ts = scipy.signal.cont2discrete((a, b, c, d), 0.01, method="zoh")
    np.testing.assert_allclose(dm.A, ad, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(dm.B, bd, rtol=1e-10, atol=1e-14)
    np.testing.assert_array_equal(dm.C, cd)
    assert dm.Ts == ts == 0.01
    assert dm.output_names == ("v_theta", "v_oc") and dm.input_names == ("v_m", "v_p")
    assert dm.state_names[0] == "theta" and dm.state_names[-1] == "q_4_rate"


def test_linear_plant_step_response_equals_continuous_solution(paper_rig: RigSpec) -> None:
    # Reference: the continuous ODE integrated by an independent solver (DOP853, rtol
    # 1e-11) under the same piecewise-constant input; 1e-7 relative to the signal size.
    model = AssumedModesModel(paper_rig, 4)
    a, b, _, _ = model.state_space()
    rows = model.output_matrix(("v_theta", "v_oc", "theta", "tip_deflection"))
    plant = LinearPlant(model)
    dt, n = 0.01, 150

    def u_of(k: int) -> np.ndarray:
        return np.array([40.0 if k < 100 else -10.0, 200.0 * np.sin(0.05 * k)])

    ys, xs = [], []
    x = np.zeros(model.n_states)
    for k in range(n):
        u_k = u_of(k)
        ys.append(plant.step(u_k, dt))

        def rhs(t: float, x: np.ndarray, u: np.ndarray = u_k) -> np.ndarray:
            return a @ x + b @ u

        sol = solve_ivp(rhs, (0, dt), x, method="DOP853", rtol=1e-11, atol=1e-14)
        x = sol.y[:, -1]
        xs.append(rows @ x)
        assert plant.signals["theta"] == pytest.approx(xs[-1][2], rel=1e-7, abs=1e-12)
        assert plant.signals["tip_deflection"] == pytest.approx(xs[-1][3], rel=1e-6, abs=1e-11)
    ys, xs = np.array(ys), np.array(xs)
    np.testing.assert_allclose(ys, xs[:, :2], rtol=1e-6, atol=1e-9 * np.abs(xs[:, :2]).max())
    assert plant.time == pytest.approx(n * dt, rel=1e-12)
    assert plant.clip_count == 0


def test_linear_plant_clips_and_resets(paper_rig: RigSpec) -> None:
    plant = LinearPlant(AssumedModesModel(paper_rig, 2))
    plant.step([80.0, 0.0], 0.01)
    assert plant.clipped and plant.clip_count == 1 and plant.signals["v_m"] == 50.0
    plant.step([10.0, 0.0], 0.01)
    assert not plant.clipped and plant.clip_count == 1
    plant.reset()
    assert plant.time == 0.0 and plant.clip_count == 0 and plant.signals["theta"] == 0.0
    for bad, match in (([1.0], r"shape \(2,\)"), ([np.inf, 0.0], "finite")):
        with pytest.raises(ValueError, match=match):
            plant.step(bad, 0.01)
    for dt in (0.0, -0.01, np.nan):
        with pytest.raises(ValueError, match="dt"):
            plant.step([0.0, 0.0], dt)
    assert plant.time == 0.0  # nothing ran


def test_bad_model_arguments(paper_rig: RigSpec) -> None:
    with pytest.raises(ValueError, match="n_modes"):
        AssumedModesModel(paper_rig, 0)
    with pytest.raises(ValueError, match="coupling"):
        AssumedModesModel(paper_rig, 2, coupling="printed")
    with pytest.raises(ValueError, match="damping"):
        AssumedModesModel(paper_rig, 2, damping="rayleigh")
    with pytest.raises(TypeError, match="rig"):
        AssumedModesModel({"beam": 1}, 2)  # type: ignore[arg-type]
    model = AssumedModesModel(paper_rig, 2)
    with pytest.raises(ValueError, match="outputs: unknown output 'tip'"):
        model.output_matrix(("tip",))
    with pytest.raises(ValueError, match="hub"):
        model.natural_frequencies("pinned")
    with pytest.raises(ValueError, match="Ts"):
        model.discretize(0.0)


def test_discrete_model_validates_shapes() -> None:
    eye = np.eye(2)
    with pytest.raises(ValueError, match="A must be a square"):
        DiscreteModel(np.ones((2, 3)), eye, eye, eye, 0.1)
    with pytest.raises(ValueError, match=r"D must have shape \(2, 2\)"):
        DiscreteModel(eye, eye, eye, np.zeros((1, 2)), 0.1)
    with pytest.raises(ValueError, match="B must be finite"):
        DiscreteModel(eye, np.full((2, 2), np.nan), eye, eye, 0.1)
    with pytest.raises(ValueError, match="Ts"):
        DiscreteModel(eye, eye, eye, eye, -1.0)
    dm = DiscreteModel(eye, eye, eye, eye, 0.1)
    with pytest.raises(ValueError):
        dm.A[0, 0] = 2.0  # stored read-only


def test_paper_state_space_shapes(paper_rig: RigSpec) -> None:
    # (31)-(34) with E3: A is 2(N+1) square, B is 2(N+1) x 2, C is 2 x 2(N+1).
    a, b, c, d = AssumedModesModel(paper_rig, 4).state_space()
    assert a.shape == (10, 10) and b.shape == (10, 2) and c.shape == (2, 10) and d.shape == (2, 2)
    np.testing.assert_array_equal(b[:5], 0.0)
    assert c[0, 0] == 0.3979 and np.all(c[:, 5:] == 0.0)
    assert scipy.linalg.norm(d) == 0.0


def test_linear_plant_zoh_cache_is_bounded(paper_rig: RigSpec) -> None:
    # 20 000 distinct dt used to keep 20 000 matrix pairs; now the least recently used are
    # dropped past ZOH_CACHE_SIZE, and the results do not depend on the cache.
    from reduced_model import ZOH_CACHE_SIZE

    model = AssumedModesModel(paper_rig, 2)
    plant, fresh = LinearPlant(model), LinearPlant(model)
    dts = 0.001 + 1e-6 * np.arange(200)
    for dt in dts:
        plant.step([10.0, 50.0], float(dt))
    assert len(plant._steps) == ZOH_CACHE_SIZE
    for dt in dts:  # every step computed afresh gives the same state
        fresh._steps.clear()
        fresh.step([10.0, 50.0], float(dt))
    np.testing.assert_allclose(plant.x, fresh.x, rtol=1e-12, atol=1e-15)
    plant.step([0.0, 0.0], float(dts[-1]))  # a recent dt is reused, not recomputed
    assert len(plant._steps) == ZOH_CACHE_SIZE
