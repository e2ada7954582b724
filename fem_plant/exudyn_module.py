"""Which of Exudyn's two compiled modules the plant runs on: ``exudynCPPfast`` where it can.

Exudyn (>= 1.13) ships ``exudynCPP``, built for any 64-bit CPU with range checks on every
vector and matrix access, and ``exudynCPPfast``, the same code without the range checks and
with AVX2. Which one a process uses is decided once, when ``exudyn`` is first imported, and
cannot change afterwards (the two register the same Python types: loading the second raises
``ImportError``). Every module of :mod:`fem_plant` that talks to Exudyn imports it from here,
so this choice comes first:

* ``FLEXLINK_EXUDYN_FAST=1`` (the default, also when unset): ``exudynCPPfast`` if the CPU
  reports AVX2, else ``exudynCPP`` (Exudyn's own fallback);
* ``FLEXLINK_EXUDYN_FAST=0``: ``exudynCPP``.

An explicit choice made through Exudyn's own switches (``sys.exudynFast`` set before the
first import, or ``EXUDYN_MODULE``) wins, and so does a process that imported ``exudyn``
before :mod:`fem_plant`: the plant then runs on whatever is loaded. :data:`MODULE_NAME` says
which one it is (``FemPlant.exudyn_module`` too).

The two give the same results to round-off: the plant's outputs agree to 1e-12 of their
scale over a manoeuvre (``tests/test_fem_solver_settings.py``; measured 3e-13), while the
fast module saves 12 to 15 % of the plant's time (docs/fem_plant.md, "Solver settings").
Exudyn prints a notice when it loads the fast module; this module swallows that one line
(it is reported by :data:`MODULE_NAME`) and passes anything else Exudyn prints through.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
from collections.abc import Mapping
from types import ModuleType

from fem_plant.errors import InputError

__all__ = ["FAST_ENVIRONMENT_VARIABLE", "FAST_MODULE", "MODULE_NAME", "REGULAR_MODULE", "exu"]

#: The switch, read once at the first import of Exudyn through this module.
FAST_ENVIRONMENT_VARIABLE = "FLEXLINK_EXUDYN_FAST"
FAST_MODULE = "exudynCPPfast"
REGULAR_MODULE = "exudynCPP"
#: What Exudyn prints when it loads the fast module (swallowed, see the module text).
_FAST_NOTICES = ("Imported exudyn fast version without range checks",)
_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


def wants_fast(environ: Mapping[str, str] | None = None) -> bool:
    """Whether :data:`FAST_ENVIRONMENT_VARIABLE` asks for the fast module (default yes).

    Raises
    ------
    InputError
        A value other than 1/0, true/false, yes/no, on/off (any case), naming it.
    """
    source: Mapping[str, str] = os.environ if environ is None else environ
    raw = source.get(FAST_ENVIRONMENT_VARIABLE)
    if raw is None or raw.strip() == "":
        return True
    value = raw.strip().lower()
    if value in _TRUE:
        return True
    if value in _FALSE:
        return False
    raise InputError(
        f"{FAST_ENVIRONMENT_VARIABLE} must be 1 (Exudyn's fast module where available) or 0 "
        f"(the regular one), got {raw!r}"
    )


def _loaded_module_name(module: ModuleType) -> str:
    name = getattr(module, "_compiledModuleName", None)
    if isinstance(name, str):
        return name
    return FAST_MODULE if f"exudyn.{FAST_MODULE}" in sys.modules else REGULAR_MODULE


def _import_exudyn() -> ModuleType:
    """Import ``exudyn`` with the module :data:`FAST_ENVIRONMENT_VARIABLE` asks for."""
    if "exudyn" in sys.modules:  # imported before fem_plant: that choice stands
        return sys.modules["exudyn"]
    user_chose = hasattr(sys, "exudynFast") or os.environ.get("EXUDYN_MODULE", "").strip() != ""
    if not user_chose:
        setattr(sys, "exudynFast", wants_fast())  # noqa: B010 - Exudyn reads sys.exudynFast
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed):
            import exudyn
    finally:
        if not user_chose:
            delattr(sys, "exudynFast")
    for line in printed.getvalue().splitlines():
        if line.strip() not in _FAST_NOTICES:
            print(line)
    return exudyn


exu = _import_exudyn()
#: The compiled module this process runs on: ``"exudynCPPfast"`` or ``"exudynCPP"``.
MODULE_NAME = _loaded_module_name(exu)
