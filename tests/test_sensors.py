"""The sensors of issue 20 item 4, each against its closed form, in the reduced model and
in the FEM truth; their rig records and rig files.

References: the clamped beam's curvature under a static tip force, ``w'' = F (L - s) / EI``
(the strain gauge); ``w(L) = F L^3 / (3 EI)`` (the tip position sensor); the acceleration
of a mode, ``-omega^2`` times its displacement (the accelerometer), and the time
derivative of the velocities (an independent reading of the same acceleration); the hub
angle in counts (the encoder). Each tolerance says where it comes from.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from fem_plant import FemPlant
from fem_plant.rig import (
    AccelerometerSpec,
    EncoderSpec,
    RigSpec,
    RigSpecError,
    StrainGaugeSpec,
    TipPositionSpec,
)
from reduced_model import AssumedModesModel, LinearPlant

GAUGE = {
    "type": "strain_gauge",
    "name": "strain_root",
    "position": 0.005,
    "gauge_length": 0.006,
    "bridge_gain": 2.5,  # V: a 10 V quarter bridge, no amplifier
    "gauge_factor": 2.1,
    "face_sign": 1,
}
SENSORS = [
    GAUGE,
    {"type": "accelerometer", "name": "a_tip", "sensitivity": 0.01},
    {"type": "tip_position", "name": "w_tip", "absolute": False},
    {"type": "tip_position", "name": "arc_tip", "absolute": True, "sensitivity": 2.0},
    {"type": "encoder", "name": "theta_counts", "counts_per_rev": 4096},
]


@pytest.fixture(scope="module")
def rig(paper_rig: RigSpec) -> RigSpec:
    return paper_rig.replace(sensors=SENSORS)


def gauge_closed_form(rig: RigSpec, force: float) -> float:
    """Bridge output of GAUGE under a static tip force F (N) on the clamped beam, V.

    Mean curvature over the grid [a, a + l_g]: F (L - s_mid) / EI (linear in s), the +y
    face's strain -(t_b / 2) times it.
    """
    beam, root = rig.beam, rig.hub.radius
    mid = GAUGE["position"] + 0.5 * GAUGE["gauge_length"] - root
    curvature = force * (beam.length - mid) / beam.bending_stiffness
    strain = -0.5 * beam.thickness * curvature
    return GAUGE["bridge_gain"] * GAUGE["gauge_factor"] * strain


# ---------------------------------------------------------------------- rig records
def test_names_units_and_rest_outputs(rig: RigSpec) -> None:
    assert rig.output_names == (
        "v_theta", "v_oc", "strain_root", "a_tip", "w_tip", "arc_tip", "theta_counts"
    )  # fmt: skip
    assert rig.input_names == ("v_m", "v_p")
    assert rig.output_units["theta_counts"] == "counts"
    # At rest at the hub angle theta only the angle sensors read: k_theta theta, the
    # ground-fixed tip sensor 2 V/m * (r + L) theta, the encoder 4096 theta / (2 pi).
    theta = 0.9948
    np.testing.assert_allclose(
        rig.rest_outputs(theta),
        [0.3979 * theta, 0, 0, 0, 0, 2.0 * theta, 4096 * theta / (2 * math.pi)],
        rtol=1e-15,
    )
    assert isinstance(rig.sensors[0], StrainGaugeSpec)
    assert isinstance(rig.sensors[1], AccelerometerSpec)
    assert isinstance(rig.sensors[2], TipPositionSpec)
    assert isinstance(rig.sensors[4], EncoderSpec)


def test_rig_file_round_trip_and_the_paper_rig_unchanged(rig, paper_rig, tmp_path) -> None:
    path = tmp_path / "rig.toml"
    rig.to_toml(path)
    assert "[[sensors]]" in path.read_text()
    assert RigSpec.from_toml(path) == rig
    # A file that starts from the paper's rig and adds a gauge, as a user writes it.
    (tmp_path / "gauge.toml").write_text(
        'base = "paper"\n\n[[sensors]]\ntype = "strain_gauge"\nname = "strain_root"\n'
        "position = 0.005\ngauge_length = 0.006\nbridge_gain = 2.5\ngauge_factor = 2.1\n"
    )
    assert RigSpec.from_toml(tmp_path / "gauge.toml") == paper_rig.replace(sensors=[GAUGE])
    # The paper's rig has no arrays and its dict (a run's identity) has no new keys.
    assert paper_rig.sensors == () and paper_rig.actuators == ()
    assert "sensors" not in paper_rig.to_dict() and "actuators" not in paper_rig.to_dict()


@pytest.mark.parametrize(
    ("entry", "path", "match"),
    [
        ({**GAUGE, "type": "laser"}, "sensors[0].type", "must be one of"),
        ({**GAUGE, "gauge_length": -1e-3}, "sensors[0].gauge_length", "positive"),
        ({**GAUGE, "position": 0.998}, "sensors[0].gauge_length", "beyond the beam tip"),
        ({**GAUGE, "name": "v_oc"}, "sensors[0].name", "built-in signal"),
        ({**GAUGE, "name": "strain root"}, "sensors[0].name", "letters, digits"),
        ({**GAUGE, "colour": "red"}, "sensors[0].colour", "unknown key"),
        ({"type": "encoder", "name": "c", "counts_per_rev": 0}, "sensors[0].counts_per_rev",
         "whole number"),
        ({"type": "encoder", "name": "c", "counts_per_rev": 1.5}, "sensors[0].counts_per_rev",
         "whole number"),
        ({"type": "accelerometer", "name": "a", "sensitivity": 0.0}, "sensors[0].sensitivity",
         "non-zero"),
        ({"type": "encoder", "name": "c"}, "sensors[0]", "counts_per_rev"),
    ],
)
def test_bad_sensors_are_named(paper_rig, entry, path, match) -> None:
    with pytest.raises(RigSpecError, match=match) as info:
        paper_rig.replace(sensors=[entry])
    assert info.value.path == path


def test_two_sensors_of_one_name_are_refused(paper_rig) -> None:
    with pytest.raises(RigSpecError, match="used twice") as info:
        paper_rig.replace(sensors=[GAUGE, {**GAUGE, "position": 0.5}])
    assert info.value.path == "sensors[1].name"


# ---------------------------------------------------------------------- reduced model
def test_reduced_model_strain_gauge_static_tip_load(rig) -> None:
    # The kept modes' static response to a tip force, q = K_qq^-1 phi(L) F, read by the
    # gauge's row of C. The modal series of the root curvature converges slowly (each mode
    # has zero curvature at the free end, the static shape has F L / EI at the root):
    # 1.1 % off at N = 4, 0.15 % at N = 10, 5e-6 at N = 40 (measured); within 2e-3 and 1e-4.
    force = 0.1
    for n_modes, rel in ((10, 2e-3), (40, 1e-4)):
        model = AssumedModesModel(rig, n_modes)
        q = np.linalg.solve(model.K[1:, 1:], model.modes.tip() * force)
        row = model.output_matrix(["strain_root"])[0, 1 : n_modes + 1]
        assert row @ q == pytest.approx(gauge_closed_form(rig, force), rel=rel)


def test_reduced_model_tip_position_and_encoder_rows(rig) -> None:
    model = AssumedModesModel(rig, 4)
    c = model.output_matrix(["w_tip", "arc_tip", "theta_counts", "tip_deflection", "theta"])
    np.testing.assert_array_equal(c[0], c[3])  # w(L), hub frame
    np.testing.assert_allclose(c[1], 2.0 * (1.0 * c[4] + c[3]), rtol=1e-15)  # (r + L) theta + w
    np.testing.assert_allclose(c[2], 4096 / (2 * math.pi) * c[4], rtol=1e-15)
    # Static tip load, through the modes: w(L) = F L^3 / (3 EI), the series 6.2e-4 short at
    # N = 4 (measured).
    q = np.linalg.solve(model.K[1:, 1:], model.modes.tip() * 0.1)
    closed = 0.1 * rig.beam.length**3 / (3 * rig.beam.bending_stiffness)
    assert c[0, 1:5] @ q == pytest.approx(closed, rel=2e-3)


def test_reduced_model_accelerometer_in_a_free_mode(rig) -> None:
    # Undamped, the hub free: started in an eigenvector v of (K, M) at rest, the state's
    # acceleration is -omega^2 v, so the accelerometer reads -omega^2 (r + L, phi(L)) . v:
    # the mode-shape acceleration, exact to rounding.
    undamped = rig.replace(damping_ratio=0.0, hub={"friction": 0.0})
    model = AssumedModesModel(undamped, 4)
    w2, vectors = scipy.linalg.eigh(model.K, model.M)
    c, d = model.output_maps(["a_tip"])
    n1 = 5
    shape = np.concatenate([[1.0], model.modes.tip()])  # r + L = 1 m
    for k in (1, 2, 4):
        x = np.concatenate([vectors[:, k], np.zeros(n1)])
        assert c[0] @ x == pytest.approx(-0.01 * w2[k] * shape @ vectors[:, k], rel=1e-9)
    assert d.shape == (1, 2) and np.all(d != 0.0)  # v_m and v_p accelerate the tip at once


def test_reduced_model_accelerometer_is_the_derivative_of_the_velocities(rig) -> None:
    # d/dt [(r + L) theta' + w'(L)], by central differences of the plant's own velocities
    # on a fine step (5e-6 s: the truncation error h^2 a''' / 6 is below 1e-6 of the
    # acceleration), under a motor and an actuator step (the D term included).
    model = AssumedModesModel(rig, 4)
    velocity = model.output_matrix(["theta_rate", "tip_velocity"]).sum(axis=0)  # r + L = 1
    plant = LinearPlant(model)
    h = 5e-6
    for _ in range(2000):  # 10 ms into the steps
        plant.step([20.0, 100.0], h)
    before = velocity @ plant.x
    plant.step([20.0, 100.0], h)
    a = plant.signals["a_tip"] / 0.01
    plant.step([20.0, 100.0], h)
    after = velocity @ plant.x
    assert a == pytest.approx((after - before) / (2 * h), rel=1e-6)


def test_accelerometer_gives_the_model_a_feedthrough(rig, paper_rig) -> None:
    assert not AssumedModesModel(paper_rig, 2).has_feedthrough
    model = AssumedModesModel(rig, 2)
    assert model.has_feedthrough
    dm = model.discretize(0.01)
    assert dm.output_names == rig.output_names
    assert dm.state_names[-2:] == ("v_m_prev", "v_p_prev")


def test_static_correction_is_refused_with_actuator_arrays(paper_rig) -> None:
    from fem_plant.rig import FilmActuatorSpec

    second = FilmActuatorSpec(
        name="v_p2", film=paper_rig.actuator, voltage_min=-200.0, voltage_max=200.0
    )
    with pytest.raises(ValueError, match=r"static_correction: .*actuator arrays .*'v_p2'"):
        AssumedModesModel(paper_rig.replace(actuators=[second]), 2, static_correction=True)


@pytest.mark.parametrize("n_modes", [1, 2, 4])
def test_static_correction_gives_the_bending_sensors_their_exact_static_gains(
    rig, n_modes
) -> None:
    # References, each closed form: the gauge under a tip force (gauge_closed_form); the
    # gauge under the actuator's moment pair, which bends only the film's span (G3: a
    # self-equilibrated pair), so a root gauge outside it reads exactly 0; the hub-carried
    # tip sensor under the pair, w(L) = int_a^b (L - s) kappa ds with kappa = -face_sign
    # c_a / EI on the film. The corrected model gives them for any N (to rounding); the
    # kept modes alone do not (below).
    beam, act = rig.beam, rig.actuator
    c_a = act.d31 * act.youngs_modulus * act.width * beam.thickness / 2.0
    kappa = -act.face_sign * c_a / beam.bending_stiffness
    a, b = act.start - rig.hub.radius, act.end - rig.hub.radius
    w_tip = kappa * (beam.length * (b - a) - (b**2 - a**2) / 2.0)
    corrected = AssumedModesModel(rig, n_modes, static_correction=True)
    assert "strain_root" in corrected.static_outputs
    assert "a_tip" not in corrected.static_outputs
    assert "theta_counts" not in corrected.static_outputs
    gauge_tip = corrected.static_response(["strain_root"], "tip_force")[0]
    w_pair = corrected.static_response(["w_tip"], "v_p")[0]
    assert gauge_tip == pytest.approx(gauge_closed_form(rig, 1.0), rel=1e-9)
    assert w_pair == pytest.approx(w_tip, rel=1e-9)
    # the pair's reading on a gauge inside the film's span, the scale of the root gauge's
    inside = abs(GAUGE["bridge_gain"] * GAUGE["gauge_factor"] * 0.5 * beam.thickness * kappa)
    gauge_pair = corrected.static_response(["strain_root"], "v_p")[0]
    assert abs(gauge_pair) < 1e-9 * inside
    # the kept modes alone put 52 %, 83 %, 101 % of that on the root gauge at N = 1, 2, 4
    # (the curvature's series converges slowly at the film's ends)
    bare = AssumedModesModel(rig, n_modes).static_response(["strain_root"], "v_p")[0]
    assert abs(bare) > 0.3 * inside
    # the correction reaches the outputs: the corrected C, D of the gauge at rest under a
    # held v_p (accelerations zero) give the same static reading
    c, d = corrected.output_maps(["strain_root"])
    n1 = n_modes + 1
    q = np.linalg.solve(corrected.K[1:, 1:], corrected.F[1:, 1])
    assert abs(c[0, 1:n1] @ q + d[0, 1]) < 1e-9 * abs(gauge_tip)


# ---------------------------------------------------------------------- FEM truth
def test_fem_strain_gauge_and_tip_position_static_tip_load(rig) -> None:
    # reset(tip_force) is the static equilibrium under the force, hub clamped at 0. A small
    # force keeps the geometric nonlinearity (foreshortening, O((w/L)^2)) below 1e-6; the
    # 16-element mesh's Hermite interpolation is exact for the static cubic (a node at each
    # gauge end), so what is left is the solver's: 3.5e-8 and 6e-8 (measured); 1e-6.
    force = 1e-3
    plant = FemPlant(rig, drive="prescribed")
    plant.reset(tip_force=force)
    s = plant.signals
    assert s["strain_root"] == pytest.approx(gauge_closed_form(rig, force), rel=1e-6)
    closed = force * rig.beam.length**3 / (3 * rig.beam.bending_stiffness)
    assert s["w_tip"] == pytest.approx(closed, rel=1e-6)
    assert s["arc_tip"] == pytest.approx(2.0 * closed, rel=1e-6)  # hub at 0
    assert s["theta_counts"] == 0.0
    # (a_tip is the released beam's: the force is gone as soon as the plant steps, and
    # the accelerations of the reset state are computed without it.)


def test_fem_encoder_counts_and_absolute_tip_at_a_held_angle(rig) -> None:
    theta = 0.3
    plant = FemPlant(rig, drive="prescribed", hub_angle=theta)
    s = plant.signals
    assert s["theta_counts"] == pytest.approx(4096 * theta / (2 * math.pi), rel=1e-14)
    assert s["arc_tip"] == pytest.approx(2.0 * 1.0 * theta, rel=1e-12)
    assert s["w_tip"] == pytest.approx(0.0, abs=1e-12)


def test_fem_accelerometer_in_free_vibration_of_the_first_mode(rig) -> None:
    # Clamped hub, plucked, left to ring: after 2 s the stiffness-proportional damping (G7)
    # has taken the higher modes down (mode 2 at zeta 6.3 %: by e^-7.7), and the tip moves
    # in mode 1, w'' = -omega_1^2 w - 2 zeta_1 omega_1 w' with the mesh's own omega_1. Mode
    # 2's rest is 5e-4 of mode 1's acceleration (its acceleration is as large as mode 1's
    # after a point pluck), the one-sided rate's error in the damping term ~1e-4: 8e-4 of
    # the peak (measured); within 2e-3.
    plant = FemPlant(rig, drive="prescribed")
    plant.reset(tip_force=0.05)
    zeta, w1 = rig.damping_ratio, plant.omega_1
    w_prev = None
    errors, peak = [], 0.0
    dt = 0.002
    for _ in range(round(2.2 / dt)):
        plant.step([0.0, 0.0], dt)
        w = plant.signals["w_tip"]
        if plant.time > 2.0 and w_prev is not None:
            rate = (w - w_prev) / dt  # one-sided; only scales the small damping term
            closed = -(w1**2) * w - 2 * zeta * w1 * rate
            a = plant.signals["a_tip"] / 0.01
            errors.append(a - closed)
            peak = max(peak, abs(a))
        w_prev = w
    assert peak > 0.1  # m/s^2: the mode is still ringing
    assert np.max(np.abs(errors)) < 2e-3 * peak


def test_fem_and_reduced_accelerometer_agree_under_a_motor_step(rig) -> None:
    # The same damping model as the FEM's (stiffness-proportional, G7): a 10 V motor step
    # for 1 s, the tip acceleration of the FEM and of the 8-mode model within 1 % of its
    # peak (3.9 m/s^2; measured: 0.48 %, the model's truncation and the nonlinear FEM;
    # with modal damping the model's lightly damped high modes ring in the acceleration).
    fem = FemPlant(rig)
    reduced = LinearPlant(AssumedModesModel(rig, 8, damping="stiffness"))
    y_fem = np.array([fem.step([10.0, 0.0], 0.01) for _ in range(100)])
    y_red = np.array([reduced.step([10.0, 0.0], 0.01) for _ in range(100)])
    j = rig.output_names.index("a_tip")
    peak = np.max(np.abs(y_fem[:, j]))
    assert peak > 0.03
    assert np.max(np.abs(y_fem[:, j] - y_red[:, j])) < 1e-2 * peak
    # The other outputs too: the strain gauge within 1 % of its peak (measured 0.09 %).
    g = rig.output_names.index("strain_root")
    assert np.max(np.abs(y_fem[:, g] - y_red[:, g])) < 1e-2 * np.max(np.abs(y_fem[:, g]))


# ---------------------------------------------------------------------- in the loop
def test_the_encoder_is_read_in_whole_counts_by_the_loop(rig) -> None:
    # Its own quantization (issue 20): the loop rounds it to whole counts unless given a
    # quantizer; the plant's signal stays continuous.
    from studies.harness import OpenLoop, simulate
    from studies.loop import LoopOptions, Quantizer

    plant = LinearPlant(AssumedModesModel(rig, 2))
    ref = rig.rest_outputs(0.0)
    traj = simulate(plant, OpenLoop(lambda t: np.array([5.0, 0.0]), 0.01), ref, 0.3, 0.01)
    read = traj.measurement_of("theta_counts")
    assert read is not None and np.max(np.abs(read)) > 10
    np.testing.assert_array_equal(read, np.round(read))
    true = traj.signals["theta_counts"][: len(read)]  # at the sample instants (substeps 1)
    assert np.max(np.abs(read - true)) <= 0.5
    assert not np.all(true == np.round(true))
    assert traj.meta["loop"]["encoder_counts"] == ["theta_counts"]
    # A quantizer of the loop's own replaces it (here a coarse one of 4 counts).
    loop = LoopOptions(quantizers={"theta_counts": Quantizer(step=4.0)})
    plant.reset()
    coarse = simulate(
        plant, OpenLoop(lambda t: np.array([5.0, 0.0]), 0.01), ref, 0.3, 0.01, loop=loop
    ).measurement_of("theta_counts")
    assert coarse is not None
    np.testing.assert_array_equal(coarse % 4.0, 0.0)


def test_make_mpc_scales_and_noise_per_sensor(rig) -> None:
    from studies.controllers import ENCODER_QUANTIZATION_STD, _mpc_settings, _tuning

    model = AssumedModesModel(rig, 2).discretize(0.01)
    tune = _tuning("balanced")
    settings = _mpc_settings(rig, model, tune)
    scale = settings["output_scale"]
    noise = settings["estimator_options"]["measurement_noise_std"]
    names = rig.output_names
    # Angle sensors: one radian of hub angle; the encoder's noise its quantization's RMS.
    assert scale[names.index("theta_counts")] == pytest.approx(4096 / (2 * math.pi))
    assert scale[names.index("arc_tip")] == pytest.approx(2.0)
    assert noise[names.index("theta_counts")] == ENCODER_QUANTIZATION_STD
    # Vibration sensors: the tuning's fraction of the peak after a full motor step.
    for name in ("strain_root", "a_tip", "w_tip"):
        j = names.index(name)
        assert scale[j] > 0 and noise[j] == pytest.approx(tune.sensor_noise_fraction * scale[j])
