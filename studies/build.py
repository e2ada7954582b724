"""Plants, predictors and controllers from a configuration: the one way every study builds them.

The paper job (:mod:`studies.paper`) and every mismatch case (:mod:`studies.mismatch`)
describe their runs as configurations (:mod:`studies.config`) and build them here:

* :func:`make_plant`: the truth plant, ``FemPlant`` on the truth rig or the paper's linear
  N-mode process (``LinearPlant``);
* :func:`make_controller`: the controller designed on the *predictor's* rig (the truth rig
  with the configured parameter errors), through :func:`studies.controllers.make_mpc` and
  :func:`studies.controllers.make_pi`;
* :func:`build_run`: both of the above, the reference and the loop's imperfections
  (:class:`studies.loop.LoopOptions` of the ``loop`` table and ``manoeuvre.noise_std``,
  :func:`studies.config.loop_options`), ready for :func:`studies.harness.simulate`;
* :func:`simulate_run`: that simulation, with every setting from the configuration.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fem_plant.rig import RigSpec
from studies.config import loop_options, normalise_config, predictor_rig

__all__ = [
    "BuiltRun",
    "build_run",
    "make_controller",
    "make_plant",
    "quintic_reference",
    "simulate_run",
]


@dataclass(frozen=True, eq=False)
class BuiltRun:
    """Everything a closed-loop run needs except the plant (built fresh per run).

    Attributes
    ----------
    config : dict
        The configuration in normal form (:func:`studies.config.normalise_config`).
    truth, predictor_rig : RigSpec
        The truth's rig and the rig the designer believes.
    predictor : AssumedModesModel
        The controller's continuous-time model (on ``predictor_rig``).
    controller : LinearMPC or PIController
    reference : ndarray, shape (2,), or callable
        The output reference [v_theta, v_oc], V, or ``reference(t)`` for a quintic move.
    preview : int
        Reference samples previewed by the controller (the MPC's p for a quintic move).
    theta_ref : float
        The set point, rad.
    loop : LoopOptions
        The loop's imperfections: delay, ``manoeuvre.noise_std`` and the ADCs (ideal when
        the configuration leaves them at their defaults).
    """

    config: dict[str, Any]
    truth: RigSpec
    predictor_rig: RigSpec
    predictor: Any
    controller: Any
    reference: Any
    preview: int
    theta_ref: float
    loop: Any = None

    def __getitem__(self, name: str) -> Any:
        # Read access by name, as the earlier dict of studies.mismatch.build_case offered.
        return getattr(self, name)


def quintic_reference(theta_ref: float, move_time: float) -> Callable[[float], float]:
    """theta_r(t) = theta_ref s(t / T), s = 10 t^3 - 15 t^4 + 6 t^5 (rest to rest), rad."""

    def theta(t: float) -> float:
        tau = min(max(t / move_time, 0.0), 1.0)
        return theta_ref * tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)

    return theta


def make_plant(config: Mapping[str, Any]) -> Any:
    """A fresh truth plant of a configuration (``plant``, ``truth``, ``fem_elements``,
    ``process_modes``): ``FemPlant`` or the paper's linear process ``LinearPlant``."""
    config = normalise_config(config, check_memory=False)
    truth = RigSpec.paper().replace(**config["truth"])
    if config["plant"] == "reduced":
        from reduced_model import AssumedModesModel, LinearPlant

        return LinearPlant(AssumedModesModel(truth, config["process_modes"]))
    from fem_plant import FemPlant  # Exudyn is imported only when the FEM is used

    return FemPlant(truth, n_elements=config["fem_elements"])


def _controller(config: dict[str, Any], pred_rig: RigSpec) -> tuple[Any, Any]:
    from reduced_model import AssumedModesModel
    from studies.controllers import make_mpc, make_pi

    pred, ctrl = config["predictor"], config["controller"]
    model = AssumedModesModel(
        pred_rig,
        pred["n_modes"],
        pred["coupling"],
        pred["damping"],
        static_correction=pred["static_correction"],  # film_mechanics: pred_rig's (I6)
    )
    if ctrl["kind"] == "pi":
        return model, make_pi(pred_rig, ctrl["Ts"])
    controller = make_mpc(
        pred_rig,
        model.discretize(ctrl["Ts"]),
        p=ctrl["p"],
        m=ctrl["m"],
        output_weights=ctrl["output_weights"],
        move_weights=ctrl["move_weights"],
        **({} if ctrl["tuning"] is None else {"tuning": ctrl["tuning"]}),
    )
    return model, controller


def make_controller(config: Mapping[str, Any]) -> Any:
    """The configured controller (``controller``, ``predictor``, ``truth``), designed on the
    predictor's rig: ``LinearMPC`` on its ZOH model or the symmetric-optimum PI."""
    config = normalise_config(config, check_memory=False)
    truth = RigSpec.paper().replace(**config["truth"])
    return _controller(config, predictor_rig(truth, config["predictor"]))[1]


def build_run(config: Mapping[str, Any], *, check_memory: bool = True) -> BuiltRun:
    """Normalise and check a configuration and build its controller and reference.

    Raises :class:`~fem_plant.errors.InputError` naming the dotted key for anything invalid,
    before any simulation.
    """
    config = normalise_config(config, check_memory=check_memory)
    truth = RigSpec.paper().replace(**config["truth"])
    pred_rig = predictor_rig(truth, config["predictor"])
    model, controller = _controller(config, pred_rig)
    man, ctrl = config["manoeuvre"], config["controller"]
    theta_ref = math.radians(man["set_point_deg"])
    k_theta = truth.hub.encoder_gain
    if man["move_time"] > 0:
        theta_r = quintic_reference(theta_ref, man["move_time"])

        def reference(t: float) -> np.ndarray:
            return np.array([k_theta * theta_r(t), 0.0])

        preview = ctrl["p"] if ctrl["kind"] == "mpc" else 0
    else:
        reference = np.array([k_theta * theta_ref, 0.0])  # type: ignore[assignment]
        preview = 0
    return BuiltRun(
        config=config,
        truth=truth,
        predictor_rig=pred_rig,
        predictor=model,
        controller=controller,
        reference=reference,
        preview=preview,
        theta_ref=theta_ref,
        loop=loop_options(config),
    )


def simulate_run(built: BuiltRun, plant: Any = None, **kwargs: Any) -> Any:
    """Simulate a built run: :func:`studies.harness.simulate` with the configuration's
    duration, Ts, reference (and its preview), loop options and noise seed.

    Parameters
    ----------
    built : BuiltRun
        From :func:`build_run`.
    plant : Plant, optional
        The truth; default a fresh :func:`make_plant` of the configuration.
    **kwargs
        Passed on to ``simulate`` (``abort``, ``shape_interval``, ``meta``, ...).

    Returns
    -------
    Trajectory
    """
    from studies.harness import simulate

    config = built.config
    man, ctrl = config["manoeuvre"], config["controller"]
    return simulate(
        make_plant(config) if plant is None else plant,
        built.controller,
        built.reference,
        man["duration"],
        ctrl["Ts"],
        preview=built.preview,
        seed=man["seed"],
        loop=built.loop,
        **kwargs,
    )
