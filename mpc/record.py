"""What a controller records at each step, declared by the controller itself.

A controller that keeps a per-step record (its ``last`` attribute after each ``step``)
declares the fields the closed loop should keep, as ``step_record``: a tuple of
:class:`RecordField`. :func:`studies.harness.simulate` copies exactly those attributes of
``controller.last`` into preallocated arrays, and ``studies.trajectory.Trajectory`` stores
them in its ``record`` with their dtypes, per-sample dimensions and units. A controller
without ``step_record`` records nothing beyond the loop's own signals. (The split of
do-mpc's ``Data`` and ``MPCData``: the base record is the loop's, a controller adds its own.)
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["RecordField"]


class RecordField(NamedTuple):
    """One field of a controller's per-step record.

    Attributes
    ----------
    attr : str
        Attribute of the controller's step record (``controller.last``).
    name : str
        Name of the array in the trajectory's record (and in its ``.npz`` file).
    dtype : type
        ``float``, ``int``, ``bool`` or ``str``: the stored array's dtype.
    dims : tuple of str
        Names of the per-sample dimensions (``()`` for a scalar per sample); the stored
        array has shape ``(K, *dims)``, each dimension at least 1.
    unit : str
        Unit of the values (``""`` for none).
    """

    attr: str
    name: str
    dtype: type
    dims: tuple[str, ...]
    unit: str
