"""The Exudyn FEM truth as a plant kind (``plant = "fem"``).

Its setting: ``fem_elements`` (None: the plant's default mesh), at least one element per
segment between film ends (a node at every film end).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from mpc.errors import InputError
from mpc.validation import check_integer, type_error
from studies.registry import PlantKind, register_plant
from studies.settings import Settings, param

if TYPE_CHECKING:
    from fem_plant import FemPlant
    from studies.run import RunSpec

__all__ = ["FemSettings"]


def _default_elements() -> int:
    from fem_plant.plant import DEFAULT_N_ELEMENTS  # the plant's own default (one source)

    return DEFAULT_N_ELEMENTS


@dataclass(frozen=True)
class FemSettings(Settings):
    """The FEM truth's settings.

    Attributes
    ----------
    elements : int
        ANCF elements of the beam (``fem_elements`` in a file; None: the plant's default).
    """

    elements: int | None = field(default=None, metadata=param("FEM elements", key="fem_elements"))

    def __post_init__(self) -> None:
        elements = _default_elements() if self.elements is None else self.elements
        object.__setattr__(
            self,
            "elements",
            check_integer("fem_elements", elements, minimum=1, type_error=type_error),
        )


def _check(run: RunSpec) -> None:
    from fem_plant.mesh import minimum_elements

    least = minimum_elements(run.truth)
    elements = run.plant.settings.elements
    if elements < least:
        raise InputError(
            f"fem_elements: must be at least {least} for this rig (a node at every film "
            f"end), got {elements}"
        )


def _build(run: RunSpec) -> FemPlant:
    from fem_plant import FemPlant  # Exudyn is imported only when the FEM is used

    return FemPlant(run.truth, n_elements=run.plant.settings.elements)


register_plant(
    PlantKind(
        name="fem",
        label="FEM truth",
        short="FEM",
        settings=FemSettings,
        build=_build,
        describe=lambda s: f"the Exudyn FEM truth ({s.elements} elements)",
        noun=lambda s: "FEM truth",
        check=_check,
        shapes=True,
        colour=(214, 39, 40),
    )
)
