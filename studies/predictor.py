"""The designer's model of the rig: the predictor's settings and its parameter errors.

The controller is designed on what the designer believes the rig is: the truth's rig with
the payload the designer assumes, the films' mechanics the designer models (I6), and
relative errors of some parameters, ``value_predictor = value_truth * (1 + error)``.
:data:`PARAMETER_ERRORS` lists those parameters (each with the rig field it scales and its
label), :func:`predictor_rig` is the one function that applies them, and
:class:`PredictorSpec` is the ``predictor`` part of a run (:mod:`studies.run`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from fem_plant.rig import RigSpec, RigSpecError
from mpc.errors import InputError
from mpc.validation import check_choice, check_flag, check_integer, check_real, type_error
from studies.settings import FrozenDict, Settings, param

__all__ = ["PARAMETER_ERRORS", "SOURCES", "ParameterError", "PredictorSpec", "predictor_rig"]

#: Where the designer's rig comes from (``predictor.source``, issue 23): the truth itself
#: with the assumed ``errors`` (the default: the designer knows the rig as built, up to its
#: errors), the rig's data sheet (``datasheet``: the study's ``rig`` file), or the rig
#: identified from tests on the truth, started from the data sheet (``identified``:
#: :func:`studies.identification.identified_rig`).
SOURCES = ("truth", "datasheet", "identified")


@dataclass(frozen=True)
class ParameterError:
    """A parameter the predictor may get wrong by a relative error.

    Attributes
    ----------
    name : str
        Its key in ``predictor.errors`` (``"bending_stiffness"``).
    record : str or None
        The rig record that holds the field (``"beam"``), None for a top-level rig field.
    field : str
        The rig field scaled by ``1 + error`` (``"youngs_modulus"``: EI through E, the mass
        unchanged).
    label : str
        Its name in reports (``"EI error"``).
    """

    name: str
    record: str | None
    field: str
    label: str


#: Every parameter error a predictor may have, by name, in the order reports list them.
PARAMETER_ERRORS: dict[str, ParameterError] = {
    e.name: e
    for e in (
        ParameterError("bending_stiffness", "beam", "youngs_modulus", "EI error"),
        ParameterError("beam_density", "beam", "density", "beam density error"),
        ParameterError("hub_inertia", "hub", "inertia", "J_h error"),
        ParameterError("hub_friction", "hub", "friction", "B_m error"),
        ParameterError("torque_constant", "hub", "torque_constant", "k_u error"),
        ParameterError("encoder_gain", "hub", "encoder_gain", "encoder gain error"),
        ParameterError("damping_ratio", None, "damping_ratio", "damping ratio error"),
        ParameterError("actuator_coefficient", "actuator", "d31", "actuator coefficient error"),
        ParameterError("sensor_coefficient", "sensor", "d31", "sensor coefficient error"),
    )
}


def predictor_rig(
    truth: RigSpec,
    errors: Mapping[str, float] | None = None,
    *,
    tip_mass: float | None = None,
    film_mechanics: bool | None = None,
) -> RigSpec:
    """The rig the designer believes: ``truth`` with the relative ``errors`` applied
    (:data:`PARAMETER_ERRORS` names), and the assumed ``tip_mass`` (kg) and
    ``film_mechanics`` when given (None keeps the truth's). The tip body's rotary inertia
    scales with the assumed tip mass (its shape is known, its load is what is assumed).

    A truth with a motor (``truth.motor``) is believed as its equivalent first-order hub
    (:meth:`~fem_plant.rig.RigSpec.first_order`: J_h plus the reflected rotor, B_m plus the
    back-EMF damping, the derived k_u; the armature's L / R lag left out): the predictor's
    ``hub_inertia``, ``hub_friction`` and ``torque_constant`` errors scale those, and the
    MPC's predictor has the paper's state layout whatever the motor (docs/modeling.md M1).

    Raises
    ------
    InputError
        ``"errors.<name>: unknown parameter error ..."``, or ``"errors.<name>: <value> gives
        the predictor an invalid rig: ..."`` naming the error that broke it (``tip_mass``
        likewise).
    """
    truth = truth.first_order()  # M1: the designer's hub is the first-order one
    changes: dict[str, Any] = {}
    if tip_mass is not None:
        changes["tip_mass"] = tip_mass
        # The designer knows the tip body's shape, not its load: its rotary inertia scales
        # with the assumed mass (none assumed, none at all).
        if truth.tip_inertia > 0.0 and isinstance(tip_mass, int | float):
            changes["tip_inertia"] = truth.tip_inertia * float(tip_mass) / truth.tip_mass
    if film_mechanics is not None:
        changes["film_mechanics"] = film_mechanics
    for name, error in (errors or {}).items():
        entry = PARAMETER_ERRORS.get(name)
        if entry is None:
            raise InputError(
                f"errors.{name}: unknown parameter error; expected one of "
                f"{sorted(PARAMETER_ERRORS)}"
            )
        if entry.record is None:
            changes[entry.field] = getattr(truth, entry.field) * (1.0 + error)
            continue
        record = getattr(truth, entry.record)
        if record is None:  # a rig without that film: nothing to be wrong about
            if error != 0.0:
                raise InputError(
                    f"errors.{name}: the rig has no {entry.record}, so the predictor cannot "
                    f"be off in its {entry.field}; got {error!r}"
                )
            continue
        changes.setdefault(entry.record, {})[entry.field] = getattr(record, entry.field) * (
            1.0 + error
        )
    try:
        return truth.replace(**changes)
    except RigSpecError as err:
        for entry in PARAMETER_ERRORS.values():
            if err.path in (entry.field, f"{entry.record}.{entry.field}") and entry.name in (
                errors or {}
            ):
                value = (errors or {})[entry.name]
                raise InputError(
                    f"errors.{entry.name}: {value!r} gives the predictor an invalid rig: {err}"
                ) from None
        key, value = ("tip_mass", tip_mass) if tip_mass is not None else ("rig", truth)
        raise InputError(f"{key}: {value!r} gives the predictor an invalid rig: {err}") from None


@dataclass(frozen=True)
class PredictorSpec(Settings):
    """The controller's model: what the designer believes and how it is modelled.

    Attributes
    ----------
    n_modes : int
        Clamped-free modes of the assumed-modes model (the paper: 1).
    coupling : str
        Hub-mode coupling term (E1): ``"exact"`` or the paper's printed ``"paper"``.
    damping : str
        Damping model (G7): ``"modal"`` (the paper's zeta_i) or ``"stiffness"``.
    static_correction : bool
        The truncated modes' static response as a feedthrough (S1; default false, the
        paper's model).
    film_mechanics : bool
        The predictor models the films' mass and stiffness (I6); false: the paper's
        massless films (G3), whatever the truth has.
    tip_mass : float
        The payload the designer assumes, kg. Default 0 here; a run read from a study file
        or the paper job takes the tip mass of its rig (the study's ``rig`` file, else the
        paper's 0: :meth:`studies.run.RunSpec.from_dict`), so a ``truth.tip_mass`` beyond
        the rig's is a payload unknown to the controller.
    errors : mapping of str to float
        Relative errors of the :data:`PARAMETER_ERRORS` parameters against the truth, every
        one listed (0 where not given); against the data sheet with ``source =
        "datasheet"``; none with ``"identified"``.
    source : str
        One of :data:`SOURCES`: the rig the design starts from.
    datasheet : RigSpec or None
        The data sheet of ``source = "datasheet"`` and ``"identified"``: filled in from the
        run's ``rig`` (a study's ``rig`` file, else the paper's rig) when not given
        (:meth:`studies.run.RunSpec.from_dict`); ignored (None) with ``source = "truth"``.
    identification_seed : int
        The noise seed of the identification tests (``source = "identified"``).
    """

    n_modes: int = field(default=1, metadata=param("predictor modes"))
    coupling: str = field(default="exact", metadata=param("predictor coupling (E1)"))
    damping: str = field(default="modal", metadata=param("predictor damping model (G7)"))
    static_correction: bool = field(
        default=False, metadata=param("static correction of the predictor (S1)")
    )
    film_mechanics: bool = field(default=False, metadata=param("films known to the predictor (I6)"))
    tip_mass: float = field(default=0.0, metadata=param("tip mass assumed by the predictor", "kg"))
    errors: Mapping[str, float] = field(default_factory=FrozenDict)
    source: str = field(default="truth", metadata=param("design rig (truth/datasheet/identified)"))
    datasheet: RigSpec | None = field(default=None, metadata=param("data sheet of the design"))
    identification_seed: int = field(default=0, metadata=param("identification tests' seed"))

    def __post_init__(self) -> None:
        from reduced_model import COUPLINGS, DAMPINGS, check_modes  # the model's own rules

        put = object.__setattr__
        put(
            self,
            "n_modes",
            check_modes("n_modes", self.n_modes, type_error=type_error),
        )
        put(self, "coupling", check_choice("coupling", self.coupling, COUPLINGS))
        put(self, "damping", check_choice("damping", self.damping, DAMPINGS))
        put(self, "static_correction", check_flag("static_correction", self.static_correction))
        put(self, "film_mechanics", check_flag("film_mechanics", self.film_mechanics))
        tip_mass = check_real("tip_mass", self.tip_mass, type_error=type_error)
        if tip_mass < 0:
            raise InputError(f"tip_mass: must be >= 0 kg, got {self.tip_mass!r}")
        put(self, "tip_mass", tip_mass)
        if not isinstance(self.errors, Mapping):
            raise InputError(f"errors: must be a table of relative errors, got {self.errors!r}")
        for name in self.errors:
            if name not in PARAMETER_ERRORS:
                raise InputError(
                    f"errors.{name}: unknown parameter error; expected one of "
                    f"{sorted(PARAMETER_ERRORS)}"
                )
        normal = {}
        for name in PARAMETER_ERRORS:
            value = check_real(f"errors.{name}", self.errors.get(name, 0.0), type_error=type_error)
            if value <= -1.0:
                raise InputError(
                    f"errors.{name}: must be a relative error > -1, got {self.errors[name]!r}"
                )
            normal[name] = value
        put(self, "errors", FrozenDict(normal))
        put(self, "source", check_choice("source", self.source, SOURCES))
        seed = check_integer("identification_seed", self.identification_seed, minimum=0,
                             type_error=type_error)  # fmt: skip
        put(self, "identification_seed", seed)
        sheet = self.datasheet
        if self.source == "truth":
            sheet = None  # the truth's design reads no data sheet
        elif isinstance(sheet, Mapping):
            try:
                sheet = RigSpec.paper().replace(**sheet)  # a whole rig, as to_dict writes it
            except RigSpecError as err:
                raise InputError(f"datasheet.{err}") from None
        elif sheet is not None and not isinstance(sheet, RigSpec):
            raise InputError(f"datasheet: must be a rig (a table), got {sheet!r}")
        put(self, "datasheet", sheet)
        if self.source == "identified" and any(normal.values()):
            wrong = {k: v for k, v in normal.items() if v}
            raise InputError(
                f"errors: an identified predictor has no assumed errors (its values are the "
                f"fit's), got {wrong}"
            )

    def rig(self, truth: RigSpec, identified: RigSpec | None = None) -> RigSpec:
        """The rig the designer believes (:func:`predictor_rig`): the design's starting
        rig (``truth``; the data sheet; ``identified``, the identified rig, for ``source =
        "identified"``) with this predictor's tip mass, film mechanics and errors."""
        start = truth
        if self.source != "truth":
            if self.datasheet is None:
                raise InputError(
                    f"datasheet: source = {self.source!r} needs the rig's data sheet (the "
                    "study's rig file), got none"
                )
            start = self.datasheet
        if self.source == "identified":
            if identified is None:
                raise InputError("source: 'identified' needs the identified rig")
            start = identified
        return predictor_rig(
            start, self.errors, tip_mass=self.tip_mass, film_mechanics=self.film_mechanics
        )

    @classmethod
    def label(cls, key: str) -> tuple[str, str] | None:
        """(label, unit) of a key, ``errors.<name>`` included (relative: in %)."""
        if key.startswith("errors."):
            entry = PARAMETER_ERRORS.get(key.split(".", 1)[1])
            return (entry.label, "%") if entry is not None else None
        return super().label(key)
