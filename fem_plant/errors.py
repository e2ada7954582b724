"""The project's exceptions, as the FEM plant and the rig use them.

The hierarchy itself, with its tree, is :mod:`mpc.errors` (the root of the import graph:
the controller package imports nothing of the truth's); this module re-exports it and adds
the FEM's own :class:`PlantError`, a :class:`~mpc.errors.RunError`.
"""

from __future__ import annotations

from mpc.errors import FlexlinkError, InputError, InputTypeError, RunError

__all__ = [
    "FlexlinkError",
    "InputError",
    "InputTypeError",
    "PlantError",
    "RunError",
]


class PlantError(RunError):
    """The Exudyn solver failed to advance the plant (e.g. Newton did not converge).

    The plant keeps the state of the last step that succeeded: ``time``, ``signals`` and
    ``beam_shape()`` still read it, and further ``step`` calls raise again until
    ``reset()``.

    Attributes
    ----------
    time : float
        Simulation time at which the solver gave up, s.
    reason : str
        Exudyn's description of the failure.
    last_good_time : float
        Time of the last state that was reached successfully, s.
    """

    def __init__(self, time: float, reason: str, last_good_time: float) -> None:
        self.time = float(time)
        self.reason = reason
        self.last_good_time = float(last_good_time)
        super().__init__(
            f"Exudyn solver failed at t = {self.time:.6g} s: {reason} "
            f"(last good state at t = {self.last_good_time:.6g} s; call reset() to restart)"
        )
