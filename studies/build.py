"""Plants, predictors, controllers and references from a run: the one builder of every study.

The paper job (:mod:`studies.paper`) and every mismatch case (:mod:`studies.mismatch`)
describe their runs as :class:`~studies.run.RunSpec` and build them here:

* :func:`build_plant`: a fresh truth plant of the run (its plant kind's ``build``: the
  ``FemPlant`` on the truth rig, or the paper's linear N-mode process);
* :func:`build_controller`: the controller designed on the *predictor's* rig (its
  controller kind's ``build``, through :func:`studies.controllers.make_mpc` and
  :func:`studies.controllers.make_pi` for the paper's two);
* :func:`build_run`: the controller, the predictor model, the reference and the loop's
  imperfections (:class:`studies.loop.LoopOptions`), ready for
  :func:`studies.harness.simulate`;
* :func:`simulate_run`: that simulation, with every setting from the run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from fem_plant.rig import RigSpec
from mpc.errors import InputTypeError
from studies.registry import ControllerContext
from studies.run import RunSpec, check_memory

if TYPE_CHECKING:
    from reduced_model import AssumedModesModel
    from studies.harness import Controller
    from studies.loop import LoopOptions
    from studies.plant import Plant
    from studies.trajectory import Trajectory

__all__ = [
    "BuiltRun",
    "build_controller",
    "build_plant",
    "build_predictor",
    "build_run",
    "quintic_reference",
    "simulate_run",
]

Reference = np.ndarray | Callable[[float], np.ndarray]


@dataclass(frozen=True, eq=False)
class BuiltRun:
    """Everything a closed-loop run needs except the plant (built fresh per run).

    Attributes
    ----------
    run : RunSpec
        The run's description.
    predictor : AssumedModesModel
        The controller's continuous-time model (on the predictor's rig).
    controller : Controller
        The controller, designed on the predictor's rig.
    reference : ndarray, shape (n_y,), or callable
        The output reference (``[v_theta, v_oc]`` in V on the paper's rig), or
        ``reference(t)`` for a quintic move.
    preview : int
        Reference samples the controller is given ahead (its kind's preview of a moving
        reference; 0 for a step).
    loop : LoopOptions
        The loop's imperfections: delay, ``manoeuvre.noise_std`` and the ADCs.
    """

    run: RunSpec
    predictor: AssumedModesModel
    controller: Controller
    reference: Reference
    preview: int
    loop: LoopOptions

    @property
    def truth(self) -> RigSpec:
        """The truth's rig."""
        return self.run.truth

    @property
    def predictor_rig(self) -> RigSpec:
        """The rig the designer believes."""
        return self.run.predictor_rig

    @property
    def theta_ref(self) -> float:
        """The set point, rad."""
        return self.run.theta_ref

    @property
    def config(self) -> dict[str, Any]:
        """The run's dict form (its normal form)."""
        return self.run.to_dict()


def _check_run(run: object) -> RunSpec:
    if not isinstance(run, RunSpec):
        raise InputTypeError(
            f"run: expected a RunSpec (RunSpec.from_dict reads a plain dict), got "
            f"{type(run).__name__}"
        )
    return run


def quintic_reference(theta_ref: float, move_time: float) -> Callable[[float], float]:
    """theta_r(t) = theta_ref s(t / T), s = 10 t^3 - 15 t^4 + 6 t^5 (rest to rest), rad."""

    def theta(t: float) -> float:
        tau = min(max(t / move_time, 0.0), 1.0)
        return theta_ref * tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)

    return theta


def build_plant(run: RunSpec) -> Plant:
    """A fresh truth plant of ``run`` (its plant kind's ``build``)."""
    run = _check_run(run)
    return run.plant.entry.build(run)


def build_predictor(run: RunSpec) -> AssumedModesModel:
    """The controller's continuous-time model: the assumed-modes model of the predictor's
    rig with the run's modes, coupling (E1), damping (G7) and static correction (S1)."""
    from reduced_model import AssumedModesModel

    run = _check_run(run)
    p = run.predictor
    return AssumedModesModel(
        run.predictor_rig,
        p.n_modes,
        p.coupling,
        p.damping,
        static_correction=p.static_correction,  # film_mechanics: the predictor rig's (I6)
    )


def build_controller(run: RunSpec, predictor: AssumedModesModel | None = None) -> Controller:
    """The run's controller, designed on the predictor's rig (its kind's ``build``)."""
    run = _check_run(run)
    ctrl = run.controller
    model = build_predictor(run) if predictor is None else predictor
    loop = run.loop.options(run.manoeuvre.noise_std)  # the loop the designer believes
    return ctrl.entry.build(
        ControllerContext(run.predictor_rig, model, ctrl.Ts, ctrl.settings, run.theta_ref, loop)
    )


def build_run(run: RunSpec, *, memory: bool = True) -> BuiltRun:
    """Build a run's predictor, controller, reference and loop options.

    Parameters
    ----------
    run : RunSpec
        The run (``RunSpec.from_dict`` reads a plain dict).
    memory : bool
        Also refuse a run whose record cannot fit in this machine's memory.

    Raises
    ------
    InputError
        Naming the key, for anything the controller's design refuses, before any
        simulation.
    """
    run = _check_run(run)
    if memory:
        check_memory(run)
    model = build_predictor(run)
    controller = build_controller(run, model)
    man, ctrl = run.manoeuvre, run.controller
    # The outputs at rest at the set point: [k_theta theta, 0] on the paper's rig; the
    # encoders in counts and ground-fixed tip sensors of the arrays read it too (issue 20).
    at_rest = run.truth.rest_outputs
    reference: Reference
    if man.move_time > 0:
        theta_r = quintic_reference(run.theta_ref, man.move_time)

        def reference(t: float) -> np.ndarray:
            return at_rest(theta_r(t))

        preview = ctrl.entry.preview(ctrl.settings)
        if preview is None:  # a horizon the design derived (the MPC's p = None)
            preview = int(controller.design.p)  # type: ignore[attr-defined]
    else:
        reference = at_rest(run.theta_ref)
        preview = 0
    return BuiltRun(
        run=run,
        predictor=model,
        controller=controller,
        reference=reference,
        preview=preview,
        loop=run.loop.options(man.noise_std),
    )


def simulate_run(built: BuiltRun, plant: Plant | None = None, **kwargs: Any) -> Trajectory:
    """Simulate a built run: :func:`studies.harness.simulate` with the run's duration, Ts,
    reference (and its preview), loop options and noise seed.

    Parameters
    ----------
    built : BuiltRun
        From :func:`build_run`.
    plant : Plant, optional
        The truth; default a fresh :func:`build_plant` of the run.
    **kwargs
        Passed on to ``simulate`` (``abort``, ``shape_interval``, ``meta``, ...).
    """
    from studies.harness import simulate

    run = built.run
    return simulate(
        build_plant(run) if plant is None else plant,
        built.controller,
        built.reference,
        run.manoeuvre.duration,
        run.controller.Ts,
        preview=built.preview,
        seed=run.manoeuvre.seed,
        loop=built.loop,
        **kwargs,
    )
