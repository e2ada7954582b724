"""Exceptions raised by the controllers in :mod:`mpc`."""

from __future__ import annotations

__all__ = ["MPCError"]


class MPCError(ValueError):
    """A controller, estimator or problem argument is invalid.

    Subclasses :class:`ValueError` so callers can catch either. The message always
    starts with the name of the offending argument.
    """
