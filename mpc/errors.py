"""The project's exceptions: one small hierarchy for every package.

Every error the project raises on purpose is a :class:`FlexlinkError`, so a user can catch
them all, and it also subclasses the built-in it refines, so ``except ValueError`` keeps
working::

    FlexlinkError                       base of everything below
    ├── InputError (ValueError)         an invalid argument, configuration key or file
    │   ├── InputTypeError (TypeError)  ... of the wrong type
    │   ├── RigSpecError                a rig field (fem_plant.rig)
    │   └── MPCError                    a controller, estimator or problem argument (mpc)
    └── RunError (RuntimeError)         a failure while running, after the input was accepted
        └── PlantError                  the FEM solver could not advance (fem_plant.plant)

Input errors are raised before any work is done and their message starts with the name of
the offending parameter (a dotted key for configuration files) and shows the bad value;
the command line turns every :class:`InputError` into one ``error:`` line and exit status
2. Run errors say where (time, sample, case) and why.

Why it lives in :mod:`mpc`: the hierarchy must sit in a package every other one may import,
and :mod:`mpc` is the root of the project's import graph (it knows nothing of the rig, the
FEM or the studies, and imports none of them), so the controller package stays free of the
truth package while the truth, the reduced model and the studies share its errors and its
checks (:mod:`mpc.validation`). ``fem_plant.errors`` re-exports the same classes beside the
FEM's own ``PlantError``. This module imports nothing of the project.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = [
    "ErrorFactory",
    "FlexlinkError",
    "InputError",
    "InputTypeError",
    "MPCError",
    "RunError",
    "keyed",
    "under",
]


class FlexlinkError(Exception):
    """Base class of every error flexlink-mpc raises on purpose."""


class InputError(FlexlinkError, ValueError):
    """An argument, a configuration key or a file's content is invalid.

    The message starts with the parameter's name (or dotted key) and shows the bad value.
    """


class InputTypeError(InputError, TypeError):
    """An argument or configuration value has the wrong type (also a :class:`TypeError`)."""


class MPCError(InputError):
    """A controller, estimator or problem argument is invalid (:mod:`mpc`).

    An :class:`InputError`, so also a :class:`ValueError`. The message always starts with
    the name of the offending argument.
    """


class RunError(FlexlinkError, RuntimeError):
    """A run failed after its input was accepted (solver divergence, lost cluster, ...)."""


#: ``(name, reason) -> error``: how :mod:`mpc.validation` builds the error it raises.
ErrorFactory = Callable[[str, str], InputError]


def keyed(cls: type[InputError]) -> ErrorFactory:
    """An error factory ``(name, reason) -> cls("name: reason")`` for :mod:`mpc.validation`."""

    def make(name: str, reason: str) -> InputError:
        return cls(f"{name}: {reason}")

    return make


def under(prefix: str, err: InputError) -> InputError:
    """The same error (same class) with its message under the dotted ``prefix``.

    ``under("controller", InputError("p: must be ..."))`` is ``InputError("controller.p:
    must be ...")``; a message that starts with ``must`` (no key of its own) becomes
    ``"controller: must ..."``. A class with its own ``under`` method (``RigSpecError``, which
    keeps the dotted path as an attribute) prefixes itself.
    """
    own = getattr(err, "under", None)
    if callable(own):
        result = own(prefix)
        if isinstance(result, InputError):
            return result
    text = str(err)
    return type(err)(f"{prefix}: {text}" if text.startswith("must") else f"{prefix}.{text}")

