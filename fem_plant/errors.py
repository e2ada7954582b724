"""Errors raised by the finite-element plant."""

from __future__ import annotations

__all__ = ["PlantError"]


class PlantError(RuntimeError):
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
