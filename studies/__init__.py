"""Closed-loop studies: the plant protocol, simulation harness, metrics and reports."""

from studies.plant import SIGNAL_UNITS, Plant

__all__ = ["SIGNAL_UNITS", "Plant"]
