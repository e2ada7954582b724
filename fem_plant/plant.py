"""The finite-element truth plant: Exudyn ANCF beam on a rigid hub, stepped with ZOH inputs.

See ``docs/fem_plant.md`` for what is modelled, the mesh and damping choices and the
studies behind the default step size and Newton settings.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np

from fem_plant.amplifier import AmplifierDynamics
from fem_plant.damping import bending_damping
from fem_plant.errors import InputError, InputTypeError, PlantError, RunError
from fem_plant.exudyn_module import MODULE_NAME as _EXUDYN_MODULE
from fem_plant.exudyn_module import exu
from fem_plant.kinematics import angular_momentum, centre_line, slope_angle_difference
from fem_plant.linearization import LinearizedPlant, linearize
from fem_plant.mesh import beam_mesh
from fem_plant.rig import INPUT_NAMES, OUTPUT_NAMES, RigSpec
from fem_plant.system import (
    AmplifierLoads,
    BeamSystem,
    build_system,
    default_stick_stiffness,
    simulation_settings,
)
from fem_plant.tolerances import newton_absolute_tolerance as _rig_absolute_tolerance
from mpc.validation import is_integer, is_real

__all__ = [
    "ARMATURE_MIN_TIME_CONSTANT_RATIO",
    "DEFAULT_JACOBIAN_UPDATE_ANGLE",
    "DEFAULT_JUMP_SCALE",
    "DEFAULT_JUMP_SPLIT",
    "DEFAULT_JUMP_SUBSTEPS",
    "DEFAULT_NEWTON_TOLERANCE",
    "DEFAULT_N_ELEMENTS",
    "DEFAULT_REDUCED_INTEGRATION",
    "DEFAULT_REUSE_PATTERN",
    "DEFAULT_STEP_SIZE",
    "MAX_STEP_GROWTH",
    "MIN_STEP_FLOOR",
    "MIN_STEP_RATIO",
    "PER_STEP_TOLERANCE_FACTOR",
    "STEP_GROWTH_WINDOW",
    "STEP_JUMP_SUBSTEPS",
    "FemPlant",
    "PlantError",
]

#: Default mesh: 16 elements puts the first four clamped frequencies within 0.02 % of (15)
#: for the paper's rig (docs/fem_plant.md, convergence table).
DEFAULT_N_ELEMENTS = 16
#: Default integrator step, s: 5 steps per 0.01 s sample (docs/fem_plant.md, step study).
DEFAULT_STEP_SIZE = 2e-3
#: Default Newton relative residual tolerance (docs/fem_plant.md, Newton study).
DEFAULT_NEWTON_TOLERANCE = 1e-5
#: Default split of the first integrator step after an input change (step-size study).
DEFAULT_JUMP_SUBSTEPS = 16
#: The shortest integrator step, as a fraction of ``step_size``. Exudyn's generalized-alpha
#: (Arnold-Bruls, index-3 constraints) iterates on positions and updates the accelerations
#: by ``(1 - alpha_m) / ((1 - alpha_f) beta h^2)`` times each position increment, so the
#: round-off of the constrained positions (~1e-16 m) becomes an acceleration error ~1/h^2
#: that the next regular step integrates: 1e15 m/s^2 after a 1e-13 s step, a wrong state
#: that Newton accepts (docs/fem_plant.md, "Short steps"). A step of 1e-4 step_size leaves
#: the trajectory unchanged to 6e-5 of the signals (measured); shorter ones are refused.
MIN_STEP_RATIO = 1e-4
#: ... and never below this, s: the corruption sets in near 1e-9 s (paper's rig at the
#: default step, measured), so a plant with a fine step_size keeps a margin of ten.
MIN_STEP_FLOOR = 1e-8
#: No integrator step is longer than this factor times the shortest of the previous
#: ``STEP_GROWTH_WINDOW`` steps. Generalized-alpha is not stable under arbitrary changes of
#: the step size: in a mode it does not resolve (omega h >> 1: the cable's axial modes,
#: 8e3 rad/s and up, and the high bending modes) a step of length h_s leaves an algorithmic
#: acceleration of about v / (beta h_s) (v: that mode's parasitic velocity), and a following
#: step h_l carries it into its predictor as h_l^2 v / h_s. A sample pattern with an up-jump
#: of h_l / h_s = 67 (a 3e-5 s step followed by 2 ms steps, the 8.03 ms delay) multiplies
#: those modes by 1.37 per sample (linear amplification of the Arnold-Bruls recursion,
#: spectral radius 0.9, undamped mode): the residual grew 1e7-fold in 0.5 s and Newton
#: failed (docs/fem_plant.md, "Step-size changes"). A step after a short one therefore
#: grows by at most this factor, and only after this many steps at the shorter length.
#: Measured on the recursion: every delay pattern of the harness (1, 5 and 10 plant steps a
#: sample, pieces down to min_step, jump_substeps 1 to 32) stays below 0.99 per sample.
MAX_STEP_GROWTH = 8.0
#: ... the number of steps over which the shortest one bounds the next (see above).
STEP_GROWTH_WINDOW = 12
#: After an input jump, shorten only the first integrator step ("first"), or take the whole
#: first step_size in equal pieces ("step": the plant before issue 24, and the default for
#: a rig with hub Coulomb friction, whose stick-slip bristle needs it).
DEFAULT_JUMP_SPLIT = "first"
#: ``jump_substeps`` of the "step" split (the plant's default before issue 24, kept for it).
STEP_JUMP_SUBSTEPS = 8
#: The input jump, [v_m, v_p] in V, that gets the full ``jump_substeps`` split; a smaller
#: jump gets proportionally fewer pieces (None: every jump the full split).
DEFAULT_JUMP_SCALE: tuple[float, float] | None = (0.1, 0.4)
#: Hub rotation per integrator step, rad, above which a ``SolveSteps`` call computes a
#: Jacobian at every step (None: never; Exudyn's modified Newton decides alone).
DEFAULT_JACOBIAN_UPDATE_ANGLE: float | None = 2.5e-3
#: With a Jacobian at every step, Newton's relative tolerance is ``newton_tolerance`` times
#: this (a fresh Jacobian stops after about one iteration, with a larger Newton error).
PER_STEP_TOLERANCE_FACTOR = 0.1
#: The shortest armature time constant L / R the FEM integrates as a state, as a fraction
#: of ``step_size`` (docs/modeling.md M1). Generalized-alpha does not resolve a faster
#: circuit: its current rings after each voltage change, decaying by the spectral radius
#: per step; on a 10 ms sampled square wave (h = 2 ms, stiff link on the SRV02) the hub
#: rate's error against the exact reduced model is 1.2e-3 of it with the state at any
#: L / R from h / 29 to 8 h, while the first-order motor (no state) errs by 2.9e-4 at
#: L / R = h / 29 (the SRV02's 69 us), 3.0e-3 at h / 10 and 9.3e-3 at h / 4 (measured).
#: Below this fraction the FEM takes the motor's first-order equivalent.
ARMATURE_MIN_TIME_CONSTANT_RATIO = 0.1
#: Reuse the sparse LU's analysed pattern between factorizations.
DEFAULT_REUSE_PATTERN = True
#: Cable2D reduced Gauss integration (useReducedOrderIntegration = 1).
DEFAULT_REDUCED_INTEGRATION = True

#: An amplifier's slew ramp that ends inside a plant step is integrated in at least this
#: many integrator steps, the last ending where the ramp ends (docs/fem_plant.md,
#: "Amplifier dynamics"). Generalized-alpha sees each step's load at its end, a(t_{n+1}):
#: a 0.4 ms piezo ramp (200 V at 5e5 V/s) inside the 1 ms steps after the post-jump piece
#: was applied as if it ramped over 1.1 ms, which doubled the slew's effect on v_oc
#: (6.3e-6 V RMS over a 2 s 200 V step, against 3.2e-6 V at the converged settings).
RAMP_STEPS = 4
_DRIVES = ("motor", "prescribed")
_JUMP_SPLITS = ("first", "step")
#: The solver settings before issue 24's speed work (docs/fem_plant.md, "Solver settings"),
#: each spelled out, as ``FemPlant`` keywords (run on Exudyn's regular module): what the
#: benchmarks and the accuracy tests compare today's defaults with.
LEGACY_SOLVER_SETTINGS: dict[str, object] = {
    "n_elements": 16,
    "step_size": 2e-3,
    "jump_split": "step",
    "jump_substeps": 8,
    "jump_scale": None,
    "jacobian_update_angle": None,
    "reuse_pattern": False,
    "reduced_integration": False,
}
#: The accuracy contract of the defaults (docs/fem_plant.md, "Accuracy contract"): the
#: largest error over a run divided by the signal's largest magnitude, against
#: :data:`CONVERGED_REFERENCE_SETTINGS`, on the 40 V motor step and on the paper MPC's own
#: commands replayed (checked by tests/test_fem_solver_settings.py and the benchmark).
ACCURACY_CONTRACT: dict[str, float] = {"theta": 1e-4, "tip_deflection": 1.2e-3, "v_oc": 1.2e-3}
#: The converged reference of the contract, as ``FemPlant`` keywords: 32 elements (the mesh
#: error of 16 is below 5.4e-5 of the signals), h = 1.25e-4 s with every jump's first step
#: in 16 pieces, full Newton at 1e-8, full Gauss integration.
CONVERGED_REFERENCE_SETTINGS: dict[str, object] = {
    "n_elements": 32,
    "step_size": 1.25e-4,
    "jump_split": "step",
    "jump_substeps": 16,
    "jump_scale": None,
    "modified_newton": False,
    "newton_tolerance": 1e-8,
    "reduced_integration": False,
}
_HUB_BC = ("clamped", "free")
_RATE_EPS = 1e-6  # s, central-difference step for a prescribed angle without a rate
#: I5: an eigenvalue below minus this (rad^2/s^2) marks an unstable equilibrium. The free
#: hub's rigid mode without gravity comes out at 3e-4 (the numerical Jacobian's noise, paper's
#: rig, measured); with gravity the horizontal arm's hub mode is +6e-3 at 1 m/s^2 and +0.54
#: at g (the sag puts the centre of mass below the axis: stable), an arm 0.3 rad above the
#: horizontal -0.77. The noise grows with the beam's stiffness (docs/fem_plant.md).
_UNSTABLE_EIGENVALUE = 1e-3


def _check_positive_float(name: str, value: object, unit: str) -> float:
    if not is_real(value):
        raise InputError(f"{name} must be a real number in {unit}, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise InputError(f"{name} must be positive and finite ({unit}), got {value!r}")
    return value


def _check_nonnegative_float(name: str, value: object, unit: str) -> float:
    if not is_real(value):
        raise InputError(f"{name} must be a real number in {unit}, got {value!r}")
    value = float(value)
    if math.isnan(value) or value < 0.0:
        raise InputError(f"{name} must be >= 0 ({unit}), got {value!r}")
    return value


def _check_bool(name: str, value: object) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise InputError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _check_jump_scale(value: object) -> tuple[float, float] | None:
    if value is None:
        return None
    if isinstance(value, str):
        raise InputError(f'jump_scale must be None, "default" or a pair [v_m, v_p] in V, '
                         f"got {value!r}")
    if not isinstance(value, Sequence | np.ndarray) or len(value) != 2:
        raise InputError(f"jump_scale must be None or a pair [v_m, v_p] in V, got {value!r}")
    v_m, v_p = (_check_positive_float(f"jump_scale[{i}]", v, "V") for i, v in enumerate(value))
    return v_m, v_p


class FemPlant:
    """Geometrically exact Exudyn model of the rig, the truth the studies measure against.

    A rigid hub (inertia J_h) on a revolute joint, with motor torque ``k_u * v_m`` and
    viscous friction ``B_m``; an ``ObjectANCFCable2D`` beam (rho*A, EI, EA) clamped to it;
    the actuator as the G3 pair of bending moments at its film ends; the sensor read from
    the slope-angle difference across its film (G4); stiffness-proportional bending
    damping calibrated to ``rig.damping_ratio`` on the first clamped-free mode (G7); a tip
    body when ``rig.tip_mass > 0`` (a point mass; a rigid body turning with the tip slope when
    ``rig.tip_inertia > 0``). Large rotation, centrifugal stiffening and
    foreshortening are kept (N). Inputs beyond the amplifier limits are clipped. With
    ``rig.film_mechanics`` the film-covered elements are layered sections and the films'
    coefficients follow (docs/fem_plant.md, "Film mass and stiffness", I6).

    The real rig's imperfections, each off unless the rig switches it on
    (docs/fem_plant.md, docs/modeling.md I3-I5): amplifier dynamics (a slew-limited lag per
    channel after the clipping, ``rig.amplifier``), hub Coulomb friction with stick-slip
    (``rig.hub.coulomb_friction``, ``breakaway_torque``) and gravity in the plane of motion
    (``rig.gravity``, ``rig.gravity_direction``).

    Implements :class:`studies.plant.Plant`. Exudyn's generalized-alpha solver is
    initialised once per :meth:`reset` and advanced by each :meth:`step`.

    Parameters
    ----------
    rig : RigSpec
        Every physical parameter comes from here.
    n_elements : int, default 16
        Number of cable elements; at least one per segment between film ends (4 for the
        paper's rig). Nodes sit at every film end; the mesh is otherwise as uniform as
        possible (:func:`fem_plant.mesh.beam_mesh`).
    step_size : float, default 2e-3
        Largest integrator step h, s (5 steps a 10 ms sample). A ``step(u, dt)``
        takes ``ceil(dt / h)`` equal steps (after the post-jump split, ``jump_split``); no
        step is shorter than ``min_step``, and none longer than ``MAX_STEP_GROWTH`` times
        the shortest of the ``STEP_GROWTH_WINDOW`` steps before it (after a short step the
        steps grow in stages).
    drive : {"motor", "prescribed"}, default "motor"
        ``"motor"``: the hub turns under the motor torque and friction. ``"prescribed"``:
        the hub angle is imposed (kinematic drive for validation); ``v_m`` is then ignored
        (``signals["v_m"]`` reports 0).
    hub_angle : callable or float, optional
        Only for ``drive="prescribed"``: ``f(t) -> rad`` (t in s), or a constant angle
        (rad). None holds the hub at 0 (the clamped hub of Table I, E5).
    hub_rate : callable, optional
        ``f'(t) -> rad/s`` for a callable ``hub_angle``; when omitted it is a central
        difference of ``hub_angle`` (which is then evaluated at ``t +/- 1e-6`` s).
    newton_tolerance : float, default 1e-5
        Newton's relative residual tolerance (per integrator step, relative to the step's
        initial residual).
    newton_absolute_tolerance : float, optional
        Newton's absolute tolerance on the residual norm (N, N m); it must exceed the
        residual's round-off floor, or steps with tiny loads never converge. Default: ten
        times the floor estimated for this rig and mesh
        (:func:`fem_plant.tolerances.newton_absolute_tolerance`; 3.2e-7 for the paper's
        rig at 16 elements), so any rig and mesh converge with the defaults.
    modified_newton : bool, default True
        Reuse Jacobians while Newton contracts (faster; same converged result).
    spectral_radius : float, default 0.9
        Generalized-alpha spectral radius at infinite frequency, in [0, 1].
    max_newton_iterations : int, default 25
        Newton iterations per integrator step before :class:`PlantError`.
    jump_substeps : int, optional
        How finely the integration after an input change is split (``jump_split``);
        default 16 for the "first" split and 8 (``STEP_JUMP_SUBSTEPS``) for the "step"
        split. Generalized-alpha carries the (algorithmic) acceleration across a
        zero-order-hold jump: the error is first order in the step that follows the jump
        and proportional to the jump, as if the input had changed about half that step
        late (docs/fem_plant.md, "Step size and the zero-order-hold jumps"). 1 disables the
        split; at most ``step_size / (2 min_step)`` (5000 at the default step).
    jump_split : {"first", "step"}, optional
        ``"first"``: only the first integrator step after a change is shortened, to
        ``step_size / k`` (k = ``jump_substeps`` for a full jump, below; 0.125 ms by
        default); the steps after it grow back under the ``MAX_STEP_GROWTH`` rule.
        ``"step"``: the first ``step_size`` of integration after a change is taken in k
        equal pieces (continued into the next calls if the call is shorter), the plant's
        rule before issue 24. Default: "first",
        or "step" for a rig with hub Coulomb friction (the stick-slip bristle's 0.27 ms
        velocity transient must be resolved after a torque jump, or a hub held at 95 % of
        the breakaway torque slips by two creep bounds, measured); with it the default
        ``jump_substeps`` is 8, the plant's split before issue 24.
    jump_scale : pair of float, None or "default"
        The input jump [v_m, v_p], V, that gets the whole ``jump_substeps``: a jump of
        ``d`` gets ``k = ceil(jump_substeps * max(|d_m| / s_m, |d_p| / s_p))`` pieces,
        at least 1 (no split) and at most ``jump_substeps``. None splits every change
        fully. ``"default"``: (0.1, 0.4) V with the first-step split, 0.2 % of each
        amplifier's range (jumps below it are the QP's round-off and the MPC's smallest
        moves, docs/fem_plant.md "Split by the jump's size"), and None with the step split
        (a stuck hub's bristle needs small torque jumps resolved too: with the scale the
        imperfections study's friction cases leave a limit cycle or 15 times the residual
        vibration of a fine reference, measured).
    jacobian_update_angle : float or None, default 2.5e-3
        Hub rotation per integrator step, rad, above which a ``SolveSteps`` call computes a
        Jacobian at every step (Exudyn's ``modifiedNewtonJacUpdatePerStep``, with the
        relative tolerance times ``PER_STEP_TOLERANCE_FACTOR``); below it Exudyn's
        modified Newton reuses Jacobians. The rule is decided per call from the hub rate
        at its start times the call's step. The Jacobian is in absolute coordinates and
        goes stale as the hub turns: above about 1.25 rad/s at h = 2 ms modified Newton
        spends four iterations on the old one before taking a new one anyway. 0 takes a
        Jacobian every step everywhere (slower in the MPC loop); None never.
    reuse_pattern : bool, default True
        Let the sparse LU reuse its analysed sparsity pattern (``reuseAnalyzedPattern``):
        the same results, a third of each factorization saved.
    reduced_integration : bool, default True
        Cable2D reduced Gauss integration (``useReducedOrderIntegration = 1``): exact for
        the linearized beam, so frequencies, static gains and linearization are unchanged;
        the geometrically nonlinear terms change within the accuracy contract
        (docs/fem_plant.md, "Solver settings").
    armature_state : bool, optional
        Only for a rig with a voltage-driven motor with inductance (docs/modeling.md M1):
        True integrates the armature current as a state, False takes the motor's
        first-order equivalent (no L / R lag). Default: the state when ``L / R`` is at
        least ``ARMATURE_MIN_TIME_CONSTANT_RATIO`` (0.1) times ``step_size``, below it the
        equivalent (generalized-alpha would not resolve the circuit and its error would
        exceed the lag's effect; the SRV02's 69 us at h = 2 ms: the equivalent).
    stick_stiffness : float, optional
        Only with hub Coulomb friction: the stick-slip model's bristle stiffness, N m/rad
        (default :func:`fem_plant.system.default_stick_stiffness`, the rig's rigid inertia
        times (2 pi 50 Hz)^2). The stuck hub deviates from its sticking angle by at most
        ``T_s / stick_stiffness`` (the model's creep bound).

    Attributes
    ----------
    time : float
        Simulation time since reset, s.
    signals : dict[str, float]
        ``theta`` (rad), ``theta_rate`` (rad/s), ``tip_deflection`` (m, hub frame),
        ``v_theta`` (V), ``v_oc`` (V; 0 without a sensor), ``v_m`` and ``v_p`` (V, as
        applied: the amplifiers' output at the end of the step), plus ``slope_difference``
        (rad, sensor film end minus start; only with a sensor) and ``tip_x`` (m, the tip's
        hub-frame coordinate along the undeformed beam; shows foreshortening), and with
        arrays each array input and sensor output by its name (``tip_acceleration``, m/s^2,
        with an accelerometer).
    clipped : bool
        Whether the last step clipped its input.
    clip_count : int
        Steps since reset that clipped.
    u : ndarray, shape (n_u,)
        The amplifiers' output [v_m, v_p, ...] (:attr:`inputs`) at the end of the last
        step, V (part of the state: with amplifier dynamics the next step starts from it).
    command : ndarray, shape (n_u,)
        The clipped command of the last step, V (equal to ``u`` with ideal amplifiers).
    holding_torque : float
        The hub torque that holds the initial state of :meth:`reset` in static equilibrium,
        N m (counter-clockwise positive): 0 unless gravity or a ``tip_force`` loads the
        beam. ``holding_torque / k_u`` is the motor voltage that holds it.
    node_x : ndarray, shape (n_elements + 1,)
        Node positions from the hub axis, m.
    min_step : float
        Shortest step the plant takes, ``max(MIN_STEP_RATIO * step_size, MIN_STEP_FLOOR)``,
        s (2e-7 s by default); ``step`` refuses a shorter ``dt`` (``MIN_STEP_RATIO`` says
        why).
    omega_1 : float
        First clamped-free frequency of this mesh (with the tip mass), rad/s; the damping
        is calibrated on it.
    bending_damping : float
        Cable2D bending damping d_b, N m^2 s (of the bare beam's elements; with
        ``rig.film_mechanics`` a layered element gets ``d_b EI_e / EI``, I6).
    armature_state : bool
        Whether the motor's armature current is a state of this plant (M1; the
        ``armature_state`` argument or its default rule); :attr:`armature_current` reads it.
    exudyn_module : str
        Exudyn's compiled module this process runs on, ``"exudynCPPfast"`` or
        ``"exudynCPP"`` (:mod:`fem_plant.exudyn_module`: the ``FLEXLINK_EXUDYN_FAST``
        switch).
    """

    #: The input and output names, in the order ``step`` takes and returns them (the
    #: plant protocol of ``studies.plant``): u = [v_m, v_p], y = [v_theta, v_oc], V, for
    #: the paper's rig; an instance has its rig's (``rig.input_names``,
    #: ``rig.output_names``: the arrays of issue 20 after these).
    inputs: tuple[str, ...] = INPUT_NAMES
    outputs: tuple[str, ...] = OUTPUT_NAMES

    def __init__(
        self,
        rig: RigSpec,
        n_elements: int = DEFAULT_N_ELEMENTS,
        step_size: float = DEFAULT_STEP_SIZE,
        drive: str = "motor",
        hub_angle: Callable[[float], float] | float | None = None,
        hub_rate: Callable[[float], float] | None = None,
        *,
        newton_tolerance: float = DEFAULT_NEWTON_TOLERANCE,
        newton_absolute_tolerance: float | None = None,
        modified_newton: bool = True,
        spectral_radius: float = 0.9,
        max_newton_iterations: int = 25,
        jump_substeps: int | None = None,
        stick_stiffness: float | None = None,
        jump_split: str | None = None,
        jump_scale: Sequence[float] | str | None = "default",
        jacobian_update_angle: float | None = DEFAULT_JACOBIAN_UPDATE_ANGLE,
        reuse_pattern: bool = DEFAULT_REUSE_PATTERN,
        reduced_integration: bool = DEFAULT_REDUCED_INTEGRATION,
        armature_state: bool | None = None,
    ) -> None:
        # ---- validate everything before Exudyn is touched
        if not isinstance(rig, RigSpec):
            raise InputTypeError(f"rig must be a RigSpec, got {type(rig).__name__}")
        if not is_integer(n_elements):
            raise InputError(f"n_elements must be an integer >= 1, got {n_elements!r}")
        if n_elements < 1:
            raise InputError(f"n_elements must be >= 1, got {n_elements!r}")
        self.node_x = beam_mesh(rig, int(n_elements))  # ValueError below the minimum
        if jump_split is None:  # the rig's: the stick-slip bristle needs the resolved zone
            jump_split = "step" if rig.hub.has_coulomb_friction else DEFAULT_JUMP_SPLIT
        if jump_split not in _JUMP_SPLITS:
            raise InputError(
                f"jump_split must be one of {_JUMP_SPLITS} or None, got {jump_split!r}"
            )
        self.jump_split = jump_split
        self.step_size = _check_positive_float("step_size", step_size, "s")
        if drive not in _DRIVES:
            raise InputError(f"drive must be one of {_DRIVES}, got {drive!r}")
        if drive == "motor" and (hub_angle is not None or hub_rate is not None):
            raise InputError("hub_angle and hub_rate are only used with drive='prescribed'")
        if hub_rate is not None and not callable(hub_rate):
            raise InputError(f"hub_rate must be callable, got {hub_rate!r}")
        if hub_rate is not None and not callable(hub_angle):
            raise InputError("hub_rate needs a callable hub_angle")
        if hub_angle is not None and not callable(hub_angle):
            if not is_real(hub_angle):
                raise InputError(f"hub_angle must be callable or a number (rad), got {hub_angle!r}")
            if not math.isfinite(float(hub_angle)):
                raise InputError(f"hub_angle must be finite, got {hub_angle!r}")
        self.newton_tolerance = _check_positive_float("newton_tolerance", newton_tolerance, "1")
        if newton_absolute_tolerance is None:
            self.newton_absolute_tolerance = _rig_absolute_tolerance(rig, self.node_x)
        else:
            self.newton_absolute_tolerance = _check_positive_float(
                "newton_absolute_tolerance", newton_absolute_tolerance, "residual units (N)"
            )
        if not 0.0 <= float(spectral_radius) <= 1.0:
            raise InputError(f"spectral_radius must be in [0, 1], got {spectral_radius!r}")
        if (
            isinstance(max_newton_iterations, bool)
            or not isinstance(max_newton_iterations, int | np.integer)
            or max_newton_iterations < 1
        ):
            raise InputError(
                f"max_newton_iterations must be an integer >= 1, got {max_newton_iterations!r}"
            )
        self.rig = rig
        self.inputs = rig.input_names
        self.outputs = rig.output_names
        self.exudyn_module = _EXUDYN_MODULE
        self.n_elements = int(n_elements)
        self.drive = drive
        self.modified_newton = bool(modified_newton)
        self.spectral_radius = float(spectral_radius)
        self.max_newton_iterations = int(max_newton_iterations)
        self.min_step = max(MIN_STEP_RATIO * self.step_size, MIN_STEP_FLOOR)
        if jump_substeps is None:
            jump_substeps = DEFAULT_JUMP_SUBSTEPS if jump_split == "first" else STEP_JUMP_SUBSTEPS
        max_split = max(1, math.floor(0.5 * self.step_size / self.min_step))
        if (
            isinstance(jump_substeps, bool)
            or not isinstance(jump_substeps, int | np.integer)
            or not 1 <= jump_substeps <= max_split
        ):
            raise InputError(
                f"jump_substeps must be an integer in [1, {max_split}], got {jump_substeps!r}"
            )
        self.jump_substeps = int(jump_substeps)
        if isinstance(jump_scale, str) and jump_scale == "default":
            # The stick-slip bristle also needs small torque jumps resolved: with the step
            # split every change is split fully (the plant before issue 24).
            jump_scale = DEFAULT_JUMP_SCALE if jump_split == "first" else None
        self.jump_scale = _check_jump_scale(jump_scale)
        if jacobian_update_angle is None:
            self.jacobian_update_angle = math.inf
        else:
            self.jacobian_update_angle = _check_nonnegative_float(
                "jacobian_update_angle", jacobian_update_angle, "rad"
            )
        self.reuse_pattern = _check_bool("reuse_pattern", reuse_pattern)
        self.reduced_integration = _check_bool("reduced_integration", reduced_integration)
        self.armature_state = self._check_armature_state(rig, armature_state)
        if stick_stiffness is None:
            self.stick_stiffness = default_stick_stiffness(rig)
        else:
            self.stick_stiffness = _check_positive_float(
                "stick_stiffness", stick_stiffness, "N m/rad"
            )
        self.amplifier = AmplifierDynamics(rig.amplifier)

        # ---- hub boundary condition
        self._angle_fn: Callable[[float], float] | None = None
        self._rate_fn: Callable[[float], float] | None = None
        self._clamp_angle = 0.0
        if drive == "motor":
            self._hub_mode = "free"
        elif callable(hub_angle):
            self._hub_mode = "prescribed"
            self._angle_fn = hub_angle
            if hub_rate is None:
                fn = hub_angle

                def _rate(t: float) -> float:
                    return (fn(t + _RATE_EPS) - fn(t - _RATE_EPS)) / (2.0 * _RATE_EPS)

                self._rate_fn = _rate
            else:
                self._rate_fn = hub_rate
        else:
            self._hub_mode = "clamped"
            self._clamp_angle = 0.0 if hub_angle is None else float(hub_angle)

        # ---- damping (G7): calibrated on this mesh's own first clamped-free mode, without
        # gravity (a material property; gravity's tension or sag must not change it)
        self._frequency_cache: dict[tuple[str, bool], np.ndarray] = {}
        self._equilibrium_cache: dict[str, tuple[np.ndarray, float]] = {}
        self.omega_1 = float(self._frequencies("clamped", gravity=False)[0])
        self.bending_damping = bending_damping(
            rig.beam.bending_stiffness, rig.damping_ratio, self.omega_1
        )

        # ---- the stepping system, built once
        self._sys = self._build(self._hub_mode)
        self._amplifier_loads: AmplifierLoads | None = None
        if not self.amplifier.is_ideal:
            self._amplifier_loads = AmplifierLoads(self._sys, rig)
        self._settings = simulation_settings(
            step_size=self.step_size,
            end_time=self.step_size,
            newton_tolerance=self.newton_tolerance,
            newton_absolute_tolerance=self.newton_absolute_tolerance,
            modified_newton=self.modified_newton,
            spectral_radius=self.spectral_radius,
            max_iterations=self.max_newton_iterations,
            reuse_pattern=self.reuse_pattern,
        )
        self._solver = exu.MainSolverImplicitSecondOrder()
        idx = self._sys.node_index
        self._pos_idx = idx[:, None] + np.array([0, 1])
        self._slope_idx = idx[:, None] + np.array([2, 3])
        self.reset()

    # ------------------------------------------------------------------ building
    def _check_armature_state(self, rig: RigSpec, armature_state: object) -> bool:
        """Whether the stepping system has the armature circuit as a state (M1)."""
        motor = rig.motor
        has_state = motor is not None and motor.has_current_state
        if armature_state is None:
            return bool(
                has_state
                and motor is not None
                and motor.electrical_time_constant
                >= ARMATURE_MIN_TIME_CONSTANT_RATIO * self.step_size
            )
        wanted = _check_bool("armature_state", armature_state)
        if wanted and not has_state:
            raise InputError(
                "armature_state: True needs a voltage-driven motor with inductance "
                f"(rig.motor.drive = 'voltage', inductance > 0), got motor = {motor!r}"
            )
        return wanted

    def _build(
        self,
        hub: str,
        *,
        damping: bool = True,
        tip_force: bool = False,
        gravity: bool = True,
        coulomb_friction: bool = True,
    ) -> BeamSystem:
        return build_system(
            self.rig,
            self.node_x,
            hub=hub,
            bending_damping=self.bending_damping if damping else 0.0,
            hub_angle=self._initial_angle() if hub == "clamped" else 0.0,
            hub_angle_function=self._angle_fn,
            hub_rate_function=self._rate_fn,
            tip_force=tip_force,
            gravity=gravity,
            coulomb_friction=coulomb_friction,
            stick_stiffness=self.stick_stiffness,
            reduced_integration=self.reduced_integration,
            armature=self.armature_state,
        )

    def _initial_angle(self) -> float:
        if self._angle_fn is not None:
            return float(self._angle_fn(0.0))
        return self._clamp_angle

    def _initial_rate(self) -> float:
        if self._rate_fn is not None:
            return float(self._rate_fn(0.0))
        return 0.0

    # ------------------------------------------------------------------ Plant protocol
    def reset(self, *, tip_force: float = 0.0) -> None:
        """Back to time 0 and zero input; re-initialises Exudyn's solver (once per run).

        Parameters
        ----------
        tip_force : float, default 0
            When non-zero, start from the static equilibrium of the beam under this force
            at the tip, N, perpendicular to the undeformed beam (positive along +w), with
            the hub held at its initial angle; the force is gone as soon as the plant
            steps (a "pluck": the free-decay initial condition). Also the static tip-load
            check: ``signals["tip_deflection"]`` right after reset is the static deflection.

        With gravity (``rig.gravity > 0``) the initial state is the static equilibrium of
        the beam under its weight (and ``tip_force``) with the hub held at its initial
        angle; the hub is released at the first step, unless the motor then supplies
        :attr:`holding_torque`. With Coulomb friction the hub starts stuck at its initial
        angle.
        """
        if not is_real(tip_force):
            raise InputError(f"tip_force must be a real number (N), got {tip_force!r}")
        if not math.isfinite(float(tip_force)):
            raise InputError(f"tip_force must be finite, got {tip_force!r}")
        sys_ = self._sys
        mbs = sys_.mbs
        theta0 = self._initial_angle()
        omega0 = self._initial_rate()
        ref = sys_.reference

        q0 = self._rigid_rotation(theta0)
        self.holding_torque = 0.0
        n_mech = sys_.n_mechanical  # the armature's charge (M1), if any, starts at 0
        if tip_force != 0.0:
            q0[:n_mech], self.holding_torque = self._static_state(
                float(tip_force), theta0, q0[:n_mech]
            )
        elif sys_.gravity:
            q0[:n_mech], self.holding_torque = self._equilibrium()
        # Velocities of a rigid rotation at omega0 about the origin (z x r).
        v0 = np.zeros_like(ref)
        v0[sys_.hub_index + 2] = omega0
        for idx in self._pos_idx.tolist() + self._slope_idx.tolist() + self._tip_idx():
            cur = ref[idx] + q0[idx]
            v0[idx] = omega0 * np.array([-cur[1], cur[0]])
        for i in self._tip_angle_idx():  # a tip body turns with the rigid rotation
            v0[i] = omega0

        sys_.set_motor_voltage(0.0)
        sys_.set_piezo_voltage(0.0)
        sys_.set_array_voltages([0.0] * len(self.rig.actuators))
        if self._amplifier_loads is not None:
            rest = (0.0,) * 6
            self._amplifier_loads.set(0.0, (rest, rest))  # the amplifiers at rest, 0 V
        initial = exu.ConfigurationType.Initial
        mbs.systemData.SetODE2Coordinates(q0.tolist(), configuration=initial)
        mbs.systemData.SetODE2Coordinates_t(v0.tolist(), configuration=initial)
        if sys_.friction_node is not None:
            # I4: stuck (mode 0) at the initial hub angle (the connector's coordinate is the
            # hub angle's displacement from its reference, 0).
            mbs.systemData.SetDataCoordinates([0.0, 0.0, 0.0], configuration=initial)
        self._settings.timeIntegration.startTime = 0.0
        self._settings.timeIntegration.endTime = self.step_size
        self._solver.InitializeSolver(mbs, self._settings)
        # The loads the initial accelerations were computed with (v_m, v_p, the arrays').
        self._loads: tuple[float, ...] = (0.0,) * len(self.inputs)
        self._split_left = 0.0  # s of integration still to take in post-jump pieces
        self._zone_pieces = self.jump_substeps  # pieces per step_size in that zone
        self._per_step_jacobian_steps = 0  # steps taken with a Jacobian every step
        # The last integrator steps, s (MAX_STEP_GROWTH); empty after reset: the solver's
        # initial accelerations are the consistent ones, any first step is safe.
        self._recent_steps: deque[float] = deque(maxlen=STEP_GROWTH_WINDOW)
        self._steps_taken = 0

        self.time = 0.0
        self.u = np.zeros(len(self.inputs))
        self.command = np.zeros(len(self.inputs))
        self.clipped = False
        self.clip_count = 0
        self._failure: PlantError | None = None
        self._read_state()

    def step(self, u: np.ndarray, dt: float) -> np.ndarray:
        """Advance by ``dt`` (s) with ``u = [v_m, v_p]`` (V) held (zero-order hold).

        Parameters
        ----------
        u : array_like, shape (n_u,)
            Requested motor and actuator voltages (:attr:`inputs`: v_m, v_p and the
            array actuators', docs/modeling.md C5), V; clipped to the amplifier limits.
        dt : float
            Step length, s, at least ``min_step`` (2e-7 s by default). Taken as
            ``ceil(dt / step_size)`` equal integrator steps, except after an input change
            (``jump_substeps``) and after a call much shorter than ``step_size`` (the steps
            then grow by at most ``MAX_STEP_GROWTH``, docs/fem_plant.md "Step-size changes").

        Returns
        -------
        ndarray, shape (n_y,)
            y = [v_theta, v_oc, ...] (:attr:`outputs`) at the end of the step.

        Raises
        ------
        ValueError
            Bad ``dt`` (not positive and finite, or below ``min_step``: a step that short
            cannot be integrated exactly, so it is refused rather than corrupting the state;
            merge it into a neighbouring step) or bad ``u`` (shape, NaN, inf), before
            anything runs.
        PlantError
            Exudyn failed (e.g. Newton did not converge); the plant keeps its last good
            state and refuses further steps until :meth:`reset`.
        """
        dt = _check_positive_float("dt", dt, "s")
        if dt < self.min_step * (1.0 - 1e-9):
            raise InputError(
                f"dt must be at least min_step = {self.min_step:.3g} s, got {dt!r} s: "
                "generalized-alpha turns the "
                "round-off of a step this short into spurious accelerations (docs/fem_plant.md,"
                " 'Short steps'); merge it into a neighbouring step, e.g. end a loop on "
                "round(T / dt) steps instead of stepping the float remainder T - t"
            )
        u_applied, clipped = self.rig.clip(u)
        if self._failure is not None:
            raise PlantError(self._failure.time, self._failure.reason, self.time)

        v_m = float(u_applied[0]) if self._hub_mode == "free" else 0.0
        v_p = float(u_applied[1])
        arrays = tuple(float(v) for v in u_applied[2:])  # the array actuators' (issue 20)
        if (v_m, v_p, *arrays) != self._loads and self.jump_substeps > 1:
            # The input jumped: the next step_size of integration goes in pieces (the jump
            # error of generalized-alpha scales with the steps after it, and with the jump).
            # With amplifier dynamics the command jumped: its output moves fastest now.
            # An array actuator's jump counts as a v_p jump (the same kind of load).
            d_p = max(
                [abs(v_p - self._loads[1])]
                + [abs(v - old) for v, old in zip(arrays, self._loads[2:], strict=True)]
            )
            pieces = self._jump_pieces(v_m - self._loads[0], d_p)
            if pieces > 1 or self._split_left == 0.0:
                if self._split_left > 0.0:  # a zone still running keeps its finer pieces
                    pieces = max(pieces, self._zone_pieces)
                self._zone_pieces = pieces
                zone = self.step_size if self.jump_split == "step" else self.step_size / pieces
                self._split_left = zone if pieces > 1 else 0.0
        self._loads = (v_m, v_p, *arrays)

        t_end = self.time + dt
        if self.amplifier.is_ideal:
            self._set_loads(v_m, v_p)
            self._sys.set_array_voltages(arrays)
            for t0, t1, n_steps in self._plan(dt):
                self._advance(t0, t1, n_steps)
            self.u = np.array([v_m, v_p, *arrays])
        else:  # no array actuators with amplifier dynamics (RigSpec refuses them)
            self.u = self._advance_amplified(np.array([v_m, v_p]), dt)

        self.time = t_end
        self.command = np.array([v_m, v_p, *arrays])
        self.clipped = clipped
        self.clip_count += int(clipped)
        self._read_state()
        return np.array([self.signals[name] for name in self.outputs])

    def _jump_pieces(self, d_m: float, d_p: float) -> int:
        """Pieces of the post-jump zone for an input jump of [d_m, d_p], V.

        ``jump_substeps`` for every jump without ``jump_scale``; with it, a jump the size
        of ``jump_scale`` (either channel) or larger gets ``jump_substeps`` pieces and a
        smaller one ``ceil(jump_substeps * |jump| / jump_scale)`` of the larger channel
        ratio, at least 1 (no split): the jump error is first order in the step after the
        jump and proportional to the jump (docs/fem_plant.md, "Split by the jump's size").
        """
        if self.jump_scale is None:
            return self.jump_substeps
        ratio = max(abs(d_m) / self.jump_scale[0], abs(d_p) / self.jump_scale[1])
        return int(min(self.jump_substeps, max(1, math.ceil(self.jump_substeps * ratio - 1e-9))))

    def _set_loads(self, v_m: float, v_p: float) -> None:
        """Motor drive of v_m (the torque k_u v_m, or the armature's K_a v_m, M1) and the G3
        moment pair of v_p (V) for the next solve."""
        sys_ = self._sys
        sys_.set_motor_voltage(v_m)
        # G3 moment pair(s): +face_sign*c_a*v_p at the film start, -face_sign*c_a*v_p at its
        # end (one pair per section with film mechanics, I6). A rig without an actuator has
        # no load: v_p has no effect.
        sys_.set_piezo_voltage(v_p)

    def _advance_amplified(self, command: np.ndarray, dt: float) -> np.ndarray:
        """Advance ``dt`` (s) with the amplifiers' output as the loads (I3); returns it at the end.

        The loads follow the closed-form output through Exudyn symbolic user functions
        (:class:`fem_plant.system.AmplifierLoads`): each integrator step sees
        ``a(t_{n+1})``, the time at which generalized-alpha satisfies the equations of
        motion, and the solve is not interrupted (docs/fem_plant.md, "Amplifier
        dynamics", for the measured error).
        """
        response = self.amplifier.response(self.u, command)
        loads = self._amplifier_loads
        if loads is None:  # pragma: no cover - built whenever the amplifiers have dynamics
            raise RunError("amplifier loads missing: the plant was built without dynamics")
        params = response.parameters()
        loads.set(self.time, params)
        ramp_ends = [t_s for _, _, t_s, *_ in params if t_s > 0.0]  # each ramp's end (I3)
        for t0, t1, n_steps in self._plan(dt, ramp_ends=ramp_ends):
            self._advance(t0, t1, n_steps)
        return np.array(response(dt))

    def _plan(
        self, dt: float, ramp_ends: Sequence[float] = ()
    ) -> list[tuple[float, float, int]]:
        """The integrator steps of one ``step``, as (t_start, t_end, equal steps) groups.

        First what is left of the post-jump zone (``_split_left``) in pieces of at most
        ``step_size / jump_substeps``, then the rest in steps of at most ``step_size``; each
        part in equal steps. No sliver: a rest shorter than a piece joins the zone, and a
        zone left for the next call is at least one piece (a 3e-5 s zone remainder followed
        by 2 ms steps was the 8.03 ms delay's instability). And no step longer than
        ``MAX_STEP_GROWTH`` times the shortest of the last ``STEP_GROWTH_WINDOW`` steps:
        after a short call the steps grow in stages of that factor. ``ramp_ends`` (s from
        the step's start): where the amplifiers' slew ramps end; a step boundary at each
        one inside the step, and every step before it at most ``1 / RAMP_STEPS`` of that
        ramp (never below ``min_step``).
        """
        t = self.time
        piece = self.step_size / self._zone_pieces
        zone = min(self._split_left, dt)
        if zone > 0.0 and dt - zone < piece:
            zone = dt  # no sliver of a regular step after the zone
        self._split_left -= zone
        if self._split_left < self.min_step:
            self._split_left = 0.0
        elif self._split_left < piece:
            self._split_left = piece  # nor a sliver of zone at the start of the next call
        parts = []
        if zone > 0.0:
            parts.append((t, t + zone, piece))
        if dt - zone > 0.0:
            parts.append((t + zone, t + dt, self.step_size))
        cuts = sorted(r for r in set(ramp_ends) if self.min_step <= r)
        if cuts:
            parts = self._cut_at_ramp_ends(parts, t, cuts)
        groups = []
        recent = self._recent_steps
        for start, end, longest in parts:
            while True:
                cap = longest
                if recent:
                    cap = min(longest, MAX_STEP_GROWTH * min(recent))
                n_steps = max(1, math.ceil((end - start) / cap - 1e-9))
                h = (end - start) / n_steps
                # At the growth cap, take a window's worth of steps, then let them grow.
                m = n_steps if cap == longest else min(n_steps, STEP_GROWTH_WINDOW)
                stop = end if m == n_steps else start + m * h
                groups.append((start, stop, m))
                recent.extend([h] * min(m, STEP_GROWTH_WINDOW))
                if m == n_steps:
                    break
                start = stop
        return groups

    def _cut_at_ramp_ends(
        self, parts: list[tuple[float, float, float]], t: float, cuts: list[float]
    ) -> list[tuple[float, float, float]]:
        """``parts`` (start, end, longest step) cut at ``t + cut`` for each ramp end inside
        them (not within ``min_step`` of an edge: no sliver), and inside a ramp the
        longest step capped at ``RAMP_STEPS`` steps of the shortest ramp still running."""
        out = []
        for start, end, longest in parts:
            inner = [t + c for c in cuts if start + self.min_step < t + c < end - self.min_step]
            edges = [start, *inner, end]
            for a, b in itertools.pairwise(edges):
                running = [c for c in cuts if t + c >= b - self.min_step]
                cap = longest
                if running:
                    cap = min(longest, max(running[0] / RAMP_STEPS, self.min_step))
                out.append((a, b, cap))
        return out

    def _advance(self, t_start: float, t_end: float, n_steps: int) -> None:
        """Advance Exudyn from ``t_start`` to ``t_end`` (s) in ``n_steps`` equal steps."""
        it = self._solver.it
        h = (t_end - t_start) / n_steps
        # The Jacobian rule, per SolveSteps call: the Jacobian is in absolute coordinates
        # and goes stale as the hub turns; above jacobian_update_angle of rotation per step
        # modified Newton wastes iterations on the old one before it takes a new one anyway,
        # so take one at every step; below it, reuse works (docs/fem_plant.md, "Jacobian").
        per_step = abs(float(self._v[self._sys.hub_index + 2])) * h > self.jacobian_update_angle
        newton = self._solver.newton  # the solver's own copy (InitializeSolver made it)
        if newton.modifiedNewtonJacUpdatePerStep != per_step:
            newton.modifiedNewtonJacUpdatePerStep = per_step
            # A fresh Jacobian converges in about one iteration, so the relative criterion
            # that modified Newton meets after four leaves a larger Newton error: tighten it.
            newton.relativeTolerance = self.newton_tolerance * (
                PER_STEP_TOLERANCE_FACTOR if per_step else 1.0
            )
        if per_step:
            self._per_step_jacobian_steps += n_steps
        it.startTime = t_start
        it.endTime = t_end
        it.currentStepSize = h
        it.maxStepSize = h
        ok = self._solver.SolveSteps(self._sys.mbs, self._settings)
        self._steps_taken += n_steps
        if not ok or abs(it.currentTime - t_end) > 1e-9 * max(1.0, t_end):
            exudyn_reason = self._solver.GetErrorString().strip()
            reason = "; ".join(r for r in (exudyn_reason, self._describe_failure()) if r)
            self._failure = PlantError(it.currentTime, reason, self.time)
            raise self._failure

    def _describe_failure(self) -> str:
        conv = self._solver.conv
        parts = []
        if not conv.newtonConverged:
            parts.append(
                f"Newton did not converge within {self.max_newton_iterations} iterations "
                f"(residual {conv.residual:.3g}, relative tolerance {self.newton_tolerance:g})"
            )
        if conv.newtonSolutionDiverged:
            parts.append("Newton solution diverged")
        if conv.linearSolverFailed:
            parts.append(f"linear solver failed (row {conv.linearSolverCausingRow})")
        if conv.massMatrixNotInvertible:
            parts.append("mass matrix not invertible")
        return "; ".join(parts)

    # ------------------------------------------------------------------ state access
    def _tip_idx(self) -> list[list[int]]:
        i = self._sys.tip_mass_index
        return [] if i is None else [[i, i + 1]]

    def _tip_angle_idx(self) -> list[int]:
        """The tip body's angle coordinate (a rigid tip body only: ``tip_inertia > 0``)."""
        i = self._sys.tip_mass_index
        return [] if i is None or self.rig.tip_inertia == 0.0 else [i + 2]

    def _read_state(self) -> None:
        """Copy Exudyn's current state and derive the signals (only after success)."""
        sd = self._sys.mbs.systemData
        self._q = self._sys.reference + np.asarray(sd.GetODE2Coordinates())
        self._v = np.asarray(sd.GetODE2Coordinates_t())
        rig = self.rig
        h = self._sys.hub_index
        theta = float(self._q[h + 2])
        tip = self._q[self._pos_idx[-1]]
        c, s = math.cos(theta), math.sin(theta)
        self.signals = {
            "theta": theta,
            "theta_rate": float(self._v[h + 2]),
            "tip_deflection": float(-s * tip[0] + c * tip[1]),
            "v_theta": rig.hub.encoder_gain * theta,
            "v_oc": 0.0,  # a rig without a sensor reads 0 V (the bare-rig rule of RigSpec)
            "v_m": float(self.u[0]),
            "v_p": float(self.u[1]),
        }
        if self._sys.sensor_nodes is not None:
            s_start, s_end = self._sys.sensor_nodes
            slope_diff = slope_angle_difference(
                self._q[self._slope_idx[s_start]], self._q[self._slope_idx[s_end]]
            )
            # G4: v_oc = -face_sign * s_c * (slope(end) - slope(start)); with film mechanics
            # a sum over the sensor's sections plus the actuator's extension (I6).
            segments = self._sys.sensor_segments
            if len(segments) == 1 and segments[0][:2] == (s_start, s_end):
                v_oc = segments[0][2] * slope_diff
            else:
                slopes = self._q[self._slope_idx]
                v_oc = sum(c * slope_angle_difference(slopes[a], slopes[b]) for a, b, c in segments)
            self.signals["v_oc"] = v_oc + self._sys.sensor_feedthrough * float(self.u[1])
            self.signals["slope_difference"] = slope_diff
        self.signals["tip_x"] = float(c * tip[0] + s * tip[1])
        for name, value in zip(self.inputs[2:], self.u[2:], strict=True):
            self.signals[name] = float(value)
        if rig.sensors:
            self._read_sensors(theta)

    def _read_sensors(self, theta: float) -> None:
        """The outputs of ``rig.sensors`` (issue 20), each its :class:`~fem_plant.rig.
        SensorMap` on the deformed beam: the hub angle, the hub-frame tip deflection, the
        slope-angle differences between nodes (G4's reading, invariant to the hub's
        rotation) and the tip's absolute acceleration perpendicular to the link, ``n .
        r_tt`` with ``n = (-sin theta, cos theta)`` and ``r_tt`` the tip node's
        acceleration from Exudyn's solution (the accelerations that satisfy the equations
        of motion at the end of the step)."""
        slopes = self._q[self._slope_idx]
        a_tip = 0.0
        maps = self.rig.sensor_maps()
        if any(m.tip_acceleration != 0.0 for m in maps):
            acc = np.asarray(self._sys.mbs.systemData.GetODE2Coordinates_tt())
            a_tip = float(np.array([-math.sin(theta), math.cos(theta)]) @ acc[self._pos_idx[-1]])
            self.signals["tip_acceleration"] = a_tip
        w_tip = self.signals["tip_deflection"]
        for sensor, smap, segments in zip(
            self.rig.sensors, maps, self._sys.array_sensor_slopes, strict=True
        ):
            y = smap.hub_angle * theta + smap.tip_deflection * w_tip
            y += smap.tip_acceleration * a_tip
            y += sum(c * slope_angle_difference(slopes[a], slopes[b]) for a, b, c in segments)
            self.signals[sensor.name] = float(y)

    @property
    def armature_current(self) -> float:
        """The motor's armature current, A (last good state; M1).

        The armature state's own value with a voltage-driven motor with inductance; else
        the current of the first-order motor: ``(K_a v_m - k_b N omega) / R`` for a
        voltage drive, ``K_a v_m`` for a current drive; NaN for a rig without a motor.
        """
        motor = self.rig.motor
        if motor is None:
            return math.nan
        if self._sys.armature_index is not None:
            return float(self._v[self._sys.armature_index])
        v_m = float(self.u[0]) if self._hub_mode == "free" else 0.0
        if motor.drive == "current":
            return motor.amplifier_gain * v_m
        omega = self.signals["theta_rate"]
        return (motor.amplifier_gain * v_m - motor.back_emf_per_hub_rate * omega) / (
            motor.resistance
        )

    def beam_shape(self, points_per_element: int = 8) -> np.ndarray:
        """The deformed centre line in world coordinates (last good state).

        Parameters
        ----------
        points_per_element : int, default 8
            Interpolation points per element (the cable's own cubic Hermite shape).

        Returns
        -------
        ndarray, shape (n_elements * points_per_element + 1, 2)
            x, y from root to tip, m.
        """
        if not is_integer(points_per_element):
            raise InputError(f"points_per_element must be an integer, got {points_per_element!r}")
        if points_per_element < 1:
            raise InputError(f"points_per_element must be >= 1, got {points_per_element!r}")
        return centre_line(
            self._q[self._pos_idx], self._q[self._slope_idx], self._sys.lengths, points_per_element
        )

    def node_positions(self) -> np.ndarray:
        """Nodal positions in world coordinates, m, shape (n_elements + 1, 2)."""
        return self._q[self._pos_idx].copy()

    def angular_momentum(self) -> float:
        """Total angular momentum of hub, beam and tip body about the joint axis, kg m^2/s."""
        rig = self.rig
        h = self._sys.hub_index
        total = rig.first_order_hub.inertia * float(self._v[h + 2])  # M1: with the rotor
        total += angular_momentum(
            self._q[self._pos_idx],
            self._q[self._slope_idx],
            self._v[self._pos_idx],
            self._v[self._slope_idx],
            self._sys.lengths,
            self._sys.mass_per_length,
        )
        i = self._sys.tip_mass_index
        if i is not None:
            r, v = self._q[i : i + 2], self._v[i : i + 2]
            total += rig.tip_mass * float(r[0] * v[1] - r[1] * v[0])
            if rig.tip_inertia > 0.0:  # the tip body's node: x, y and its angle
                total += rig.tip_inertia * float(self._v[i + 2])
        return total

    def solver_statistics(self) -> dict[str, int]:
        """Solver counters since reset: integrator steps, Newton iterations, Jacobians, and
        the steps taken with a Jacobian at every step (``jacobian_update_angle``)."""
        it = self._solver.it
        return {
            "steps": self._steps_taken,
            "newton_iterations": int(it.newtonStepsCount),
            "jacobians": int(it.newtonJacobiCount),
            "per_step_jacobian_steps": self._per_step_jacobian_steps,
        }

    # ------------------------------------------------------------------ analysis
    def natural_frequencies(self, hub: str = "clamped", n: int = 4) -> np.ndarray:
        """Undamped frequencies about the resting state from Exudyn's eigenvalue analysis.

        Exudyn linearizes the constrained system about the straight, resting beam and
        projects it onto the constraint null space (``ComputeODE2Eigenvalues``). With
        gravity (I5) the resting state is the static equilibrium at the initial hub angle
        (the beam's sag or tension, the hub held by :attr:`holding_torque`), so gravity's
        stiffness is in. Coulomb friction (I4) is left out: it is the sliding hub's
        linearization (a stuck hub is the clamped one).

        Parameters
        ----------
        hub : {"clamped", "free"}
            ``"clamped"``: hub angle fixed (the cantilever of (15) and Table I, E5).
            ``"free"``: hub free on its joint. Without gravity its rigid-body mode is
            dropped; with gravity it is kept: it is the hub's gravity mode (the pendulum
            mode about a hanging arm, near 0 for a horizontal one).
        n : int, default 4
            How many of the lowest frequencies to return (flexible ones, and with gravity
            and the free hub also the hub's mode). They are the lowest of the whole beam
            model, so past the first axial mode (about 7.9e3 rad/s for the paper's rig,
            above bending mode 17) axial modes are among them.

        Returns
        -------
        ndarray, shape (n,)
            rad/s, ascending.

        Raises
        ------
        ValueError
            Bad ``hub`` or ``n``; or, with gravity and the free hub, an unstable
            equilibrium (the arm above the horizontal: a negative omega^2 has no
            frequency; :meth:`linearized` still gives the matrices).
        """
        if hub not in _HUB_BC:
            raise InputError(f"hub must be one of {_HUB_BC}, got {hub!r}")
        if not is_integer(n) or n < 1:
            raise InputError(f"n must be an integer >= 1, got {n!r}")
        omega = self._frequencies(hub, gravity=True)
        if n > len(omega):
            raise InputError(f"n must be <= {len(omega)} for this mesh, got {n!r}")
        return omega[:n].copy()

    def _frequencies(self, hub: str, *, gravity: bool) -> np.ndarray:
        """All frequencies of :meth:`natural_frequencies` (cached), with or without gravity."""
        with_gravity = gravity and self.rig.gravity > 0.0
        key = (hub, with_gravity)
        if key not in self._frequency_cache:
            if not with_gravity:
                sys_ = build_system(
                    self.rig,
                    self.node_x,
                    hub=hub,
                    coulomb_friction=False,
                    reduced_integration=self.reduced_integration,
                    armature=False,
                )
                eig, _ = sys_.mbs.ComputeODE2Eigenvalues()
                omega = np.sort(np.sqrt(np.abs(np.asarray(eig))))
                if hub == "free":
                    omega = omega[1:]  # the hub's rigid rotation (omega ~ 0)
            else:
                sys_ = self._equilibrium_system(hub)
                eig, _ = sys_.mbs.ComputeODE2Eigenvalues(useAbsoluteValues=False)
                eig = np.sort(np.asarray(eig))
                if eig[0] < -_UNSTABLE_EIGENVALUE:
                    raise InputError(
                        f"hub: with gravity the {hub} hub's equilibrium at theta = "
                        f"{self._initial_angle()!r} rad is unstable (omega^2 = {eig[0]:.4g} "
                        "rad^2/s^2 < 0): it has no natural frequency; see linearized()"
                    )
                omega = np.sqrt(np.abs(eig))
            self._frequency_cache[key] = omega
        return self._frequency_cache[key]

    def _equilibrium_system(self, hub: str) -> BeamSystem:
        """A helper system (no Coulomb friction) set to gravity's static equilibrium."""
        q, torque = self._equilibrium()
        sys_ = build_system(
            self.rig,
            self.node_x,
            hub=hub,
            bending_damping=self.bending_damping,
            hub_angle=self._initial_angle(),
            coulomb_friction=False,
            reduced_integration=self.reduced_integration,
            armature=False,
        )
        mbs = sys_.mbs
        for config in (exu.ConfigurationType.Initial, exu.ConfigurationType.Current):
            mbs.systemData.SetODE2Coordinates(q.tolist(), configuration=config)
        if hub == "free":
            mbs.SetLoadParameter(sys_.motor_load, "loadVector", [0.0, 0.0, torque])
        return sys_

    def linearized(
        self, hub: str = "free", outputs: Sequence[str] = ("v_theta", "v_oc")
    ) -> LinearizedPlant:
        """This plant linearized about its resting state (same mesh and damping).

        ``M z'' + D z' + K z = B u``, ``y = C z`` (:mod:`fem_plant.linearization`): its
        :meth:`~fem_plant.linearization.LinearizedPlant.frequency_response` and, with the
        hub clamped, :meth:`~fem_plant.linearization.LinearizedPlant.static_gain` are the
        truth's references for the reduced model's frequency response and static gains.
        The resting state is the straight beam at rest, or with gravity (I5) the static
        equilibrium at the initial hub angle (hub held by :attr:`holding_torque`); Coulomb
        friction (I4) is left out, and the amplifiers' dynamics (I3) are not in B.

        Parameters
        ----------
        hub : {"free", "clamped"}
            The hub on its joint with friction B_m, or held at its initial angle.
        outputs : sequence of str
            Names from :data:`fem_plant.linearization.LINEARIZED_OUTPUTS` (``v_theta``,
            ``v_oc``, ``theta``, ``tip_deflection``), or of the rig's array sensors but
            an accelerometer (docs/modeling.md C5). B has a column per input of the rig.
        """
        equilibrium = None
        if self.rig.gravity > 0.0:
            equilibrium = self._equilibrium()[0]
        return linearize(
            self.rig,
            self.node_x,
            bending_damping=self.bending_damping,
            hub=hub,
            outputs=outputs,
            equilibrium=equilibrium,
            hub_angle=self._initial_angle(),
            reduced_integration=self.reduced_integration,
        )

    # ------------------------------------------------------------------ helpers
    def _rigid_rotation(self, theta0: float) -> np.ndarray:
        """ODE2 displacements of the straight beam rotated rigidly by ``theta0`` (rad)."""
        ref = self._sys.reference
        c, s = math.cos(theta0), math.sin(theta0)
        rot = np.array([[c, -s], [s, c]])
        q = np.zeros_like(ref)
        q[self._sys.hub_index + 2] = theta0
        for idx in self._pos_idx.tolist() + self._slope_idx.tolist() + self._tip_idx():
            q[idx] = rot @ ref[idx] - ref[idx]
        for i in self._tip_angle_idx():
            q[i] = theta0
        return q

    def _static_state(
        self, force: float, theta0: float, start: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The static equilibrium with the hub held at ``theta0`` (rad).

        Under a tip force (N, perpendicular to the undeformed beam, positive along +w) and,
        when the rig has it, gravity. Starts Newton from ``start`` (ODE2 displacements, the
        rigid rotation to ``theta0``); the static solver reduces its load step by itself when
        a full step does not converge (a heavily sagging beam).

        Returns
        -------
        q : ndarray, shape (n_ode2,)
            ODE2 displacements of the equilibrium.
        holding_torque : float
            The torque the hub constraint exerts on the hub, N m (counter-clockwise
            positive): what a motor must supply to hold it there.
        """
        sys_ = self._build("clamped", damping=False, tip_force=True)
        mbs = sys_.mbs
        direction = np.array([-math.sin(theta0), math.cos(theta0)])
        mbs.SetLoadParameter(sys_.tip_force_load, "loadVector", [*(force * direction), 0.0])
        mbs.systemData.SetODE2Coordinates(
            start.tolist(), configuration=exu.ConfigurationType.Initial
        )
        ss = exu.SimulationSettings()
        ss.solution.file.write = False
        ss.solution.sensors.active = False
        ss.staticSolver.verboseMode = 0
        # Converged when the residual is below the absolute tolerance, ten times its
        # round-off floor (fem_plant.tolerances), so that small loads converge on any rig.
        # The relative criterion (against the load step's first residual) is set out of
        # reach: at 1e-6 it accepted, after 2 iterations, a residual of 0.06 for gravity on
        # the paper's beam (a state 9 % off in tip deflection and a holding torque 8 % off;
        # the same for tip forces of 0.1 N and more), where the absolute criterion takes 6
        # quadratic iterations to 3e-8 (docs/fem_plant.md, "Gravity").
        ss.staticSolver.newton.relativeTolerance = 1e-12
        ss.staticSolver.newton.absoluteTolerance = self.newton_absolute_tolerance
        ss.staticSolver.numberOfLoadSteps = 1
        ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
        solver = exu.MainSolverStatic()
        if not solver.SolveSystem(mbs, ss):
            what = "the tip force" if not sys_.gravity else "gravity and the tip force"
            raise PlantError(0.0, f"static equilibrium under {what} failed", 0.0)
        q = np.asarray(mbs.systemData.GetODE2Coordinates())
        if q.shape != (self._sys.n_mechanical,):  # pragma: no cover - same builder
            raise RunError("static helper system has a different coordinate layout")
        torque = float(mbs.GetObjectOutput(sys_.hub_constraint, exu.OutputVariableType.Force))
        return q, torque

    def _equilibrium(self) -> tuple[np.ndarray, float]:
        """Gravity's static equilibrium at the initial hub angle (cached): q and the torque."""
        if "initial" not in self._equilibrium_cache:
            theta0 = self._initial_angle()
            start = self._rigid_rotation(theta0)
            self._equilibrium_cache["initial"] = self._static_state(0.0, theta0, start)
        q, torque = self._equilibrium_cache["initial"]
        return q.copy(), torque
