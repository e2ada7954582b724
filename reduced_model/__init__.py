"""The paper's assumed-modes reduced model: modes, matrices, state space, linear plant."""

from reduced_model.discrete import DiscreteModel, zoh_discretize
from reduced_model.linear_plant import LinearPlant
from reduced_model.model import OUTPUT_UNITS, AssumedModesModel
from reduced_model.modes import ClampedFreeModes, clamped_free_roots

__all__ = [
    "OUTPUT_UNITS",
    "AssumedModesModel",
    "ClampedFreeModes",
    "DiscreteModel",
    "LinearPlant",
    "clamped_free_roots",
    "zoh_discretize",
]
