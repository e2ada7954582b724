"""A run's identity: the hash of its description in the form case ids were first published.

A study's case id (``cases/<id>.json``, ``cases.csv``) is 12 hex digits of the SHA-1 of
the canonical JSON of the run's *published view* (:func:`published_view`): the keys of
:data:`PUBLISHED`, the layout of the first case ids, always present; every key added since
left out while it holds its default, so a run that could be written before a key existed
keeps its id, and a run that sets it hashes it. The rule is written once, here: a key added
to any part, kind or rig record later needs no entry anywhere.

* A published key a run's kind does not have (the MPC's ``controller.p`` of a PI run, the
  FEM's ``fem_elements`` of a reduced-process run) is hashed at its published default: the
  first ids hashed every key for every kind.
* The ``loop`` table (added after the first ids) is hashed, with its keys of
  :data:`PUBLISHED_LATER`, when it differs from its default, as it was when it was added.
* The MPC's ``controller.p`` of None (the horizon its design derives, issue 21) is hashed
  at its published default, 70: every shipped case left p out, and what such a case's
  horizon now is (70 on the paper's rig, longer on a heavier hub) is the model version's
  business (:mod:`studies.version`, 3), not the configuration's. An explicit 70 and a
  derived p therefore share an id.
* Every other later key (``predictor.film_mechanics``, ``controller.tuning``, an LQR's
  settings, a new rig field) is hashed when it differs from its default: the run's
  :meth:`~studies.run.RunSpec.defaults` (each setting's dataclass default).

Case ids published with the shipped studies (docs/studies/*/cases.csv) are checked against
this by the test suite (``tests/test_run_spec.py``).
"""

from __future__ import annotations

import hashlib
import json
import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from studies.run import RunSpec

__all__ = ["PUBLISHED", "PUBLISHED_LATER", "published_view", "run_id"]

_INF = math.inf

#: The layout of the first published case ids, with each key's default (the default
#: configuration's id, c6965666974b).
PUBLISHED: dict[str, Any] = {
    "plant": "fem",
    "fem_elements": 16,
    "process_modes": 4,
    "truth": {
        "beam": {
            "density": 2700.0,
            "youngs_modulus": 69000000000.0,
            "length": 1.0,
            "width": 0.035,
            "thickness": 0.0019,
        },
        "hub": {
            "inertia": 0.14,
            "friction": 0.95,
            "torque_constant": 0.06,
            "encoder_gain": 0.3979,
            "radius": 0.0,
            "coulomb_friction": 0.0,
            "breakaway_torque": 0.0,
            "stribeck_velocity": 0.01,
        },
        "sensor": {
            "d31": 2.3e-11,
            "youngs_modulus": 2000000000.0,
            "length": 0.25,
            "width": 0.035,
            "thickness": 0.001,
            "capacitance": 2.7e-06,
            "start": 0.02,
            "face_sign": -1,
            "input_resistance": _INF,
            "density": 1780.0,
        },
        "actuator": {
            "d31": 1.75e-10,
            "youngs_modulus": 65000000000.0,
            "length": 0.15,
            "width": 0.035,
            "thickness": 0.001,
            "capacitance": 2e-08,
            "start": 0.02,
            "face_sign": 1,
            "input_resistance": _INF,
            "density": 7700.0,
        },
        "amplifier": {
            "motor_voltage_min": -50.0,
            "motor_voltage_max": 50.0,
            "piezo_voltage_min": -200.0,
            "piezo_voltage_max": 200.0,
            "motor_time_constant": 0.0,
            "piezo_time_constant": 0.0,
            "motor_slew_rate": _INF,
            "piezo_slew_rate": _INF,
        },
        "tip_mass": 0.0,
        "damping_ratio": 0.01,
        "gravity": 0.0,
        "gravity_direction": -1.5707963267948966,
        "film_mechanics": False,
    },
    "predictor": {
        "n_modes": 1,
        "coupling": "exact",
        "damping": "modal",
        "static_correction": False,
        "tip_mass": 0.0,
        "errors": {
            "bending_stiffness": 0.0,
            "beam_density": 0.0,
            "hub_inertia": 0.0,
            "hub_friction": 0.0,
            "torque_constant": 0.0,
            "encoder_gain": 0.0,
            "damping_ratio": 0.0,
            "actuator_coefficient": 0.0,
            "sensor_coefficient": 0.0,
        },
    },
    "controller": {
        "kind": "mpc",
        "Ts": 0.01,
        "p": 70,
        "m": 5,
        "output_weights": None,
        "move_weights": None,
    },
    "manoeuvre": {
        "set_point_deg": 57.0,
        "duration": 4.0,
        "move_time": 0.0,
        "noise_std": [0.0, 0.0],
        "seed": 0,
    },
}

#: Tables added after the first ids, with the keys they were published with: hashed whole
#: (these keys) when the table differs from its default.
PUBLISHED_LATER: dict[str, dict[str, Any]] = {
    "loop": {
        "delay": 0.0,
        "v_theta_bits": 0,
        "v_theta_range": [-10.0, 10.0],
        "v_oc_bits": 0,
        "v_oc_range": [-10.0, 10.0],
    },
}

_MISSING = object()


def published_view(config: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """The part of a run's dict form (:meth:`RunSpec.to_dict`) its identity hashes
    (module docstring); ``defaults`` is :meth:`RunSpec.defaults` of the same run."""
    controller = config.get("controller")
    if isinstance(controller, dict) and "p" in controller and controller["p"] is None:
        # A derived horizon hashes at the published p (module docstring).
        config = {**config, "controller": {k: v for k, v in controller.items() if k != "p"}}
    out = _view(config, PUBLISHED, defaults, skip=frozenset(PUBLISHED_LATER))
    for name, published in PUBLISHED_LATER.items():
        table = config.get(name)
        if table is not None and table != defaults.get(name):
            out[name] = _view(table, published, defaults.get(name, {}))
    return out


def _view(
    node: dict[str, Any],
    published: dict[str, Any],
    defaults: Any,
    skip: frozenset[str] = frozenset(),
) -> dict[str, Any]:
    defaults = defaults if isinstance(defaults, dict) else {}
    out: dict[str, Any] = {}
    for key, default in published.items():
        value = node.get(key, default)  # a published key this run's kind does not have
        if isinstance(default, dict) and isinstance(value, dict):
            out[key] = _view(value, default, defaults.get(key))
        else:
            out[key] = value
    for key, value in node.items():
        if key in published or key in skip:
            continue
        if value != defaults.get(key, _MISSING):
            out[key] = value  # a later key, away from its default
    return out


def run_id(run: RunSpec) -> str:
    """12 hex digits of the SHA-1 of the canonical JSON of :func:`published_view`."""
    view = published_view(run._dict, run.defaults())  # read only: no copy
    text = json.dumps(view, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:12]
