"""The paper's loop, linearised, along a predictor error: where linear analysis says it fails.

:mod:`mpc.analysis` knows no rig; this module puts it to work on rigs: the MPC designed on a
predictor whose parameter is off by ``error`` (``value_predictor = value_truth * (1 +
error)``, the convention and the names of :data:`studies.predictor.PARAMETER_ERRORS`)
is closed around an N-mode reduced model of the truth, and the closed loop's spectral
radius tells stable from unstable. :func:`predicted_boundary` finds the errors where it
changes; ``docs/controller.md`` ("The loop's linear analysis") compares them with the FEM
study ``ei_jh_grid``.

Run ``python -m studies.linear_analysis`` for the table of docs/controller.md.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fem_plant.rig import RigSpec
from mpc import KalmanEstimator, LinearMPC
from mpc.analysis import ClosedLoop, close_loop, linear_controller, stability_boundary
from reduced_model import AssumedModesModel
from studies.controllers import make_mpc
from studies.predictor import predictor_rig

__all__ = [
    "DESIGN_PLANT_ERRORS",
    "closed_loop_with_errors",
    "plant_error_loops",
    "predicted_boundary",
    "previous_defaults_mpc",
    "worst_case_decay",
]

#: The uncertainty set of the estimator defaults' criterion (issue 13, section 2): the
#: 4-mode process with its EI (through E) or J_h off the nominal predictor's.
DESIGN_PLANT_ERRORS: tuple[dict[str, float], ...] = (
    {"bending_stiffness": -0.3},
    {"bending_stiffness": -0.15},
    {},
    {"bending_stiffness": 0.15},
    {"bending_stiffness": 0.3},
    {"hub_inertia": -0.3},
    {"hub_inertia": 0.5},
)


def previous_defaults_mpc(rig: RigSpec, model: Any) -> LinearMPC:
    """The MPC with the defaults before issue 13 (v_oc output and v_m input integrators,
    v_oc measurement noise 10 mV, ...), to compare with the FEM studies run with them."""
    est = KalmanEstimator(
        model,
        measurement_noise_std=(1e-3, 1e-2),
        input_noise_std=(1.0, 4.0),
        output_disturbance_noise_std=(1e-3, 1e-3),
        input_disturbance_noise_std=(0.1, 0.1),
    )
    amp = rig.amplifier
    return LinearMPC(
        model,
        move_weights=(0.3, 0.3),
        u_min=amp.lower,
        u_max=amp.upper,
        input_scale=amp.upper - amp.lower,
        output_scale=(0.3958, 0.03),
        estimator=est,
    )


def closed_loop_with_errors(
    truth: RigSpec,
    errors: dict[str, float],
    *,
    truth_modes: int = 8,
    truth_damping: str = "stiffness",
    predictor_modes: int = 1,
    Ts: float = 0.01,
    controller: Callable[[RigSpec, Any], LinearMPC] = make_mpc,
) -> ClosedLoop:
    """The linear loop of the MPC designed on the erroneous predictor, around the truth.

    Parameters
    ----------
    truth : RigSpec
        The true rig; its ``truth_modes``-mode reduced model is the plant.
    errors : dict
        Relative predictor errors by :data:`~studies.predictor.PARAMETER_ERRORS` name.
    truth_modes, predictor_modes : int
        Modes of the plant model (default 8) and of the predictor (default 1).
    truth_damping : {"stiffness", "modal"}
        Damping model of the plant model (default "stiffness", the FEM truth's, G7).
    Ts : float
        Sample time, s.
    controller : callable
        ``controller(predictor_rig, predictor_model) -> LinearMPC`` (default
        :func:`studies.controllers.make_mpc`).
    """
    rig = predictor_rig(truth, errors)
    pred = AssumedModesModel(rig, predictor_modes).discretize(Ts)
    plant = AssumedModesModel(truth, truth_modes, damping=truth_damping).discretize(Ts)
    return close_loop(linear_controller(controller(rig, pred)), plant)


def predicted_boundary(
    truth: RigSpec,
    parameter: str,
    values: Sequence[float],
    *,
    fixed: dict[str, float] | None = None,
    **kwargs: Any,
) -> list[tuple[float, float, bool]]:
    """Where the linear loop changes stability along one predictor error.

    Parameters
    ----------
    truth : RigSpec
    parameter : str
        A :data:`~studies.predictor.PARAMETER_ERRORS` name, e.g. ``"bending_stiffness"``.
    values : sequence of float
        Increasing grid of relative errors (> -1) bracketing the boundary.
    fixed : dict, optional
        Other errors held fixed (e.g. ``{"hub_inertia": -0.5}``).
    **kwargs
        Passed to :func:`closed_loop_with_errors`.

    Returns
    -------
    list of (error, spectral_radius, stable_above)
        See :func:`mpc.analysis.stability_boundary`.
    """
    base = dict(fixed or {})

    def loop(e: float) -> ClosedLoop:
        return closed_loop_with_errors(truth, {**base, parameter: e}, **kwargs)

    return stability_boundary(loop, values, tol=1e-3)


def plant_error_loops(
    rig: RigSpec,
    plant_errors: Sequence[dict[str, float]] = DESIGN_PLANT_ERRORS,
    *,
    controller: Callable[[RigSpec, Any], LinearMPC] = make_mpc,
    plant_modes: int = 4,
    predictor_modes: int = 1,
    Ts: float = 0.01,
) -> list[ClosedLoop]:
    """The linear loops of the MPC designed on ``rig`` around plants with parameter errors.

    The other framing of :func:`closed_loop_with_errors`: the predictor is the nominal
    rig's and each plant is the ``plant_modes``-mode reduced model (modal damping, the
    paper's process) of ``rig`` with ``value * (1 + error)`` (names of
    :data:`~studies.predictor.PARAMETER_ERRORS`).
    """
    pred = AssumedModesModel(rig, predictor_modes).discretize(Ts)
    K = linear_controller(controller(rig, pred))
    return [
        close_loop(K, AssumedModesModel(predictor_rig(rig, e), plant_modes).discretize(Ts))
        for e in plant_errors
    ]


def worst_case_decay(loops: Sequence[ClosedLoop], split: float = 30.0) -> tuple[float, float]:
    """The robust-decay criterion of the estimator defaults (docs/controller.md).

    Returns ``(low, high)``: the smallest decay rate (1/s, ``-Re s``) over the loops of
    the poles below ``split`` rad/s (hub, first mode, estimator: what the hub angle shows),
    and of the poles above it (the higher flexible modes: spillover).
    """
    low, high = np.inf, np.inf
    for cl in loops:
        s = cl.continuous_poles()
        below = np.abs(s.imag) < split
        low = min(low, float(-s.real[below].max()))
        if (~below).any():
            high = min(high, float(-s.real[~below].max()))
    return low, high


def _fem_grid(path: Path) -> dict[tuple[float, float], str]:
    """Status by (EI error, J_h error) of a study folder (its ``cases.csv``, or the per-case
    JSON files of the earlier layout)."""
    key = "predictor.errors."
    out: dict[tuple[float, float], str] = {}
    table = path / "cases.csv"
    if table.is_file():
        with table.open() as handle:
            for row in csv.DictReader(handle):
                e = float(row.get(key + "bending_stiffness") or 0.0)
                j = float(row.get(key + "hub_inertia") or 0.0)
                out[(e, j)] = row["status"]
        return out
    for f in sorted((path / "cases").glob("*.json")):
        d = json.loads(f.read_text())
        errs = d["config"]["predictor"]["errors"]
        out[(errs.get("bending_stiffness", 0.0), errs.get("hub_inertia", 0.0))] = d["status"]
    return out


def main(argv: Sequence[str] | None = None) -> None:
    """Print the linear loop along the EI error next to EI/J_h studies on the FEM."""
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument(
        "--previous-study",
        default="docs/studies/ei_jh_grid",
        help="folder of the EI/J_h study run with the previous defaults (the shipped one)",
    )
    ap.add_argument(
        "--current-study", default=None, help="folder of a run with the current defaults"
    )
    ap.add_argument("--truth-modes", type=int, default=8)
    ap.add_argument("--truth-damping", default="stiffness", choices=("stiffness", "modal"))
    args = ap.parse_args(argv)
    truth = RigSpec.paper()
    kw = {"truth_modes": args.truth_modes, "truth_damping": args.truth_damping}
    studies = {
        "previous": (previous_defaults_mpc, _fem_grid(Path(args.previous_study))),
        "current": (
            make_mpc,
            _fem_grid(Path(args.current_study)) if args.current_study else {},
        ),
    }
    grid_ei = sorted({e for g in studies.values() for e, _ in g[1]} | {0.0})
    grid_jh = sorted({j for g in studies.values() for _, j in g[1]} | {0.0})
    print(
        f"plant: {args.truth_modes}-mode reduced truth, {args.truth_damping} damping; "
        "spectral radius per sample (growth or decay rate 1/s), FEM status"
    )
    for name, (ctrl, fem) in studies.items():
        print(f"\n{name} defaults")
        print("| EI error | " + " | ".join(f"J_h {j:+.0%}" for j in grid_jh) + " |")
        print("|---" * (len(grid_jh) + 1) + "|")
        for e in grid_ei:
            cells = []
            for j in grid_jh:
                cl = closed_loop_with_errors(
                    truth, {"bending_stiffness": e, "hub_inertia": j}, controller=ctrl, **kw
                )
                rate = np.log(cl.spectral_radius) / cl.Ts
                status = fem.get((e, j), "")
                cells.append(f"{cl.spectral_radius:.4f} ({rate:+.2f}) {status}".strip())
            print(f"| {e:+.0%} | " + " | ".join(cells) + " |")
        for j in grid_jh:
            b = predicted_boundary(
                truth,
                "bending_stiffness",
                [-0.9, -0.6, -0.3, 0.0, 0.4, 0.8, 1.2, 1.6, 2.0, 3.0, 4.0],
                fixed={"hub_inertia": j},
                controller=ctrl,
                **kw,
            )
            text = "; ".join(f"{'stable' if up else 'unstable'} above {v:+.1%}" for v, _, up in b)
            print(f"J_h {j:+.0%}: boundary along the EI error: {text or 'none in -90..+400 %'}")


if __name__ == "__main__":
    main()
