"""The closed-loop harness: ZOH timing, records, failures, save/load."""

from __future__ import annotations

import numpy as np
import pytest

from fem_plant.rig import RigSpec
from mpc import LinearMPC
from reduced_model import AssumedModesModel, LinearPlant
from studies.harness import OpenLoop, simulate
from studies.trajectory import Trajectory


class _LoggingPlant:
    """A plant whose v_theta is its own time and v_oc the last v_m it was given."""

    inputs = ("v_m", "v_p")
    outputs = ("v_theta", "v_oc")

    def __init__(self, fail_at: float | None = None) -> None:
        self.fail_at = fail_at
        self.calls: list[tuple[float, float, float]] = []
        self.reset()

    def reset(self) -> None:
        self.time = 0.0
        self.clipped = False
        self.clip_count = 0
        self.u = np.zeros(2)
        self.calls = []
        self._signals()

    def _signals(self) -> None:
        self.signals = {
            "theta": self.time,
            "theta_rate": 1.0,
            "tip_deflection": 0.0,
            "v_theta": self.time,
            "v_oc": float(self.u[0]),
            "v_m": float(self.u[0]),
            "v_p": float(self.u[1]),
        }

    def step(self, u: np.ndarray, dt: float) -> np.ndarray:
        if self.fail_at is not None and self.time >= self.fail_at - 1e-12:
            raise RuntimeError("Newton did not converge")
        self.calls.append((self.time, dt, float(u[0])))
        self.u = np.asarray(u, float)
        self.time += dt
        self._signals()
        return np.array([self.signals["v_theta"], self.signals["v_oc"]])

    def beam_shape(self) -> np.ndarray:
        return np.array([[0.0, 0.0], [1.0, self.time]])


class _CountingController:
    """u_k = [k, 0]; remembers the measurements it saw."""

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def reset(self, u0: np.ndarray | None = None) -> None:
        self.k = 0
        self.seen = []

    def step(self, y: np.ndarray, reference: np.ndarray) -> np.ndarray:
        self.seen.append(np.array(y))
        u = np.array([float(self.k), 0.0])
        self.k += 1
        return u


def test_zero_order_hold_timing() -> None:
    plant, ctrl = _LoggingPlant(), _CountingController()
    traj = simulate(plant, ctrl, [0.0, 0.0], 0.1, 0.02, substeps=2)
    # u_k is computed from y at t_k and held over [t_k, t_k+1) in 2 equal plant steps.
    starts = np.array([c[0] for c in plant.calls])
    np.testing.assert_allclose(starts, np.arange(10) * 0.01, atol=1e-12)
    np.testing.assert_allclose([c[1] for c in plant.calls], 0.01)
    np.testing.assert_array_equal([c[2] for c in plant.calls], np.repeat(np.arange(5.0), 2))
    # y_k is the measurement at t_k: v_theta = t_k; v_oc = the input applied before t_k.
    seen = np.array(ctrl.seen)
    np.testing.assert_allclose(seen[:, 0], np.arange(5) * 0.02, atol=1e-12)
    np.testing.assert_array_equal(seen[:, 1], [0.0, 0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(traj.sample_time, np.arange(5) * 0.02)
    np.testing.assert_allclose(traj.time, np.arange(11) * 0.01, atol=1e-12)
    np.testing.assert_array_equal(traj.command[:, 0], np.arange(5.0))
    np.testing.assert_array_equal(traj.measurement, seen)
    assert traj.completed and traj.error is None


def test_failure_mid_run_keeps_what_was_computed() -> None:
    plant, ctrl = _LoggingPlant(fail_at=0.05), _CountingController()
    traj = simulate(plant, ctrl, [0.0, 0.0], 0.1, 0.01)
    assert not traj.completed
    assert "plant failed during sample 5 (t = 0.05 s)" in traj.error
    assert "Newton did not converge" in traj.error
    np.testing.assert_allclose(traj.time, np.arange(6) * 0.01, atol=1e-12)
    assert traj.command.shape == (6, 2)  # the command of the failed sample is kept
    assert np.all(np.isfinite(traj.theta))


def test_controller_failure_is_recorded() -> None:
    class Failing(_CountingController):
        def step(self, y: np.ndarray, reference: np.ndarray) -> np.ndarray:
            if self.k == 3:
                raise ValueError("infeasible")
            return super().step(y, reference)

    traj = simulate(_LoggingPlant(), Failing(), [0.0, 0.0], 0.1, 0.01)
    assert traj.error.startswith("controller failed at t = 0.03 s (sample 3): infeasible")
    assert traj.command.shape == (3, 2) and traj.time.size == 4


def test_beam_shapes_and_callable_reference() -> None:
    refs = []

    class Ref(_CountingController):
        def step(self, y: np.ndarray, reference: np.ndarray) -> np.ndarray:
            refs.append(reference.copy())
            return super().step(y, reference)

    traj = simulate(
        _LoggingPlant(), Ref(), lambda t: np.array([t, -t]), 0.1, 0.01, shape_interval=0.05
    )
    np.testing.assert_allclose(traj.shape_time, [0.0, 0.05, 0.1], atol=1e-12)
    assert traj.beam_shapes.shape == (3, 2, 2)
    np.testing.assert_allclose(traj.beam_shapes[:, 1, 1], [0.0, 0.05, 0.1], atol=1e-12)
    np.testing.assert_allclose(np.array(refs)[:, 0], np.arange(10) * 0.01, atol=1e-12)
    np.testing.assert_allclose(traj.reference[:, 1], -np.arange(10) * 0.01, atol=1e-12)


def test_measurement_noise_is_seeded() -> None:
    rig = RigSpec.paper()
    runs = [
        simulate(
            LinearPlant(AssumedModesModel(rig, 2)),
            OpenLoop(lambda t: [1.0, 0.0], 0.01),
            [0.0, 0.0],
            0.2,
            0.01,
            noise_std=[1e-3, 1e-4],
            seed=seed,
        )
        for seed in (7, 7, 8)
    ]
    assert np.array_equal(runs[0].measurement, runs[1].measurement)
    assert not np.array_equal(runs[0].measurement, runs[2].measurement)
    noise = runs[0].measurement[:, 0] - runs[0].signals["v_theta"][:-1]
    assert 0.3e-3 < np.std(noise) < 3e-3


def test_linear_plant_open_loop_matches_its_own_stepping(tmp_path) -> None:
    rig = RigSpec.paper()
    model = AssumedModesModel(rig, 4)
    traj = simulate(
        LinearPlant(model), OpenLoop(lambda t: [40.0, 0.0], 0.01), [0.0, 0.0], 1.0, 0.01
    )
    plant = LinearPlant(model)
    theta = [0.0]
    for _ in range(100):
        plant.step([40.0, 0.0], 0.01)
        theta.append(plant.signals["theta"])
    np.testing.assert_allclose(traj.theta, theta, rtol=1e-12, atol=1e-15)
    # Save / load round trip is exact.
    path = traj.save(tmp_path / "run")
    assert path.suffix == ".npz"
    loaded = Trajectory.load(path)
    assert loaded.equals(traj)
    assert loaded.meta["clip_count"] == 0


def test_round_trip_with_controller_records(tmp_path) -> None:
    rng = np.random.default_rng(0)
    traj = Trajectory(
        Ts=0.01,
        time=np.arange(4) * 0.01,
        signals={"theta": rng.normal(size=4), "tip_deflection": rng.normal(size=4)},
        sample_time=np.arange(3) * 0.01,
        measurement=rng.normal(size=(3, 2)),
        command=rng.normal(size=(3, 2)),
        reference=rng.normal(size=(3, 2)),
        record={
            "qp_status": ["solved", "solved", "max iterations"],
            "predicted_outputs": rng.normal(size=(3, 70, 2)),
            "qp_solve_time_us": rng.normal(size=3),
            "qp_solved": np.array([True, True, False]),
        },
        record_fields=tuple(
            f for f in LinearMPC.step_record
            if f.name in ("qp_status", "predicted_outputs", "qp_solve_time_us", "qp_solved")
        ),
        meta={"plant": "fem", "set_point_rad": 0.99},
        error="plant failed",
    )
    loaded = Trajectory.load(traj.save(tmp_path / "r.npz"))
    assert loaded.equals(traj)
    assert loaded.record["qp_solved"].dtype == bool and "planned_inputs" not in loaded.record
    other = Trajectory.load(traj.save(tmp_path / "s.npz"))
    shifted = other.command.copy()
    shifted[0, 0] += 1.0
    assert not other.replace(command=shifted).equals(traj)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"Ts": 0.0}, "Ts"),
        ({"duration": -1.0}, "duration"),
        ({"duration": 0.015}, "whole number of samples"),
        ({"substeps": 0}, "substeps"),
        ({"reference": [np.nan, 0.0]}, "reference"),
        ({"noise_std": [1.0]}, "noise_std"),
    ],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    args = {"reference": [0.0, 0.0], "duration": 0.1, "Ts": 0.01}
    args.update(kwargs)
    plant = _LoggingPlant()
    with pytest.raises(ValueError, match=match):
        simulate(plant, _CountingController(), **args)
    assert plant.calls == []


def test_shape_interval_needs_beam_shape() -> None:
    plant = LinearPlant(AssumedModesModel(RigSpec.paper(), 1))
    with pytest.raises(ValueError, match="beam_shape"):
        simulate(plant, _CountingController(), [0, 0], 0.1, 0.01, shape_interval=0.05)


def test_reference_preview_gives_the_next_samples() -> None:
    seen = []

    class Preview(_CountingController):
        def step(self, y: np.ndarray, reference: np.ndarray) -> np.ndarray:
            seen.append(reference.copy())
            return super().step(y, reference)

    traj = simulate(_LoggingPlant(), Preview(), lambda t: np.array([t, 0.0]), 0.05, 0.01, preview=3)
    assert seen[0].shape == (3, 2)
    # At t_k the preview is r(t_k + j Ts), j = 1..3; the record keeps r(t_k).
    np.testing.assert_allclose(seen[2][:, 0], [0.03, 0.04, 0.05], atol=1e-12)
    np.testing.assert_allclose(traj.reference[:, 0], np.arange(5) * 0.01, atol=1e-12)


def test_abort_monitor_stops_the_run() -> None:
    def monitor(signals: dict[str, float]) -> str | None:
        return "theta beyond 0.035 rad" if signals["theta"] > 0.035 else None

    traj = simulate(_LoggingPlant(), _CountingController(), [0.0, 0.0], 0.1, 0.01, abort=monitor)
    assert traj.error == "aborted at t = 0.04 s: theta beyond 0.035 rad"
    assert traj.time[-1] == pytest.approx(0.04)
