"""One BLAS thread for the command-line entry points (``python -m studies``, benchmarks).

The MPC's matrices are tiny (at most 81 x 16) and gain nothing from a multithreaded BLAS,
but OpenBLAS's worker threads keep spinning (busy-waiting) for up to about 0.1 s after
every multithreaded call elsewhere in the process (the FEM runs, Table I's eigen-analyses).
On a 2-core machine they pre-empt the control loop of their own process: single MPC steps
of 4 to 9 ms in the paper job instead of under 1 ms (issue 13, section 1;
``docs/controller.md``, "The single 4 ms steps").

The thread count of OpenBLAS, OpenMP and MKL is read from the environment when the library
is loaded, i.e. when numpy is first imported, so :func:`limit_blas_threads` must run before
that: ``studies/__init__.py`` imports no numpy, and ``studies.__main__.run`` (both
``python -m studies`` and the installed ``flexlink-studies``) and the
benchmarks call it first. A variable the user set is left alone (``OPENBLAS_NUM_THREADS=2
python -m studies ...`` gets two threads).
"""

from __future__ import annotations

import os

__all__ = ["BLAS_THREAD_VARIABLES", "limit_blas_threads"]

#: The environment variables that set the thread pools of OpenBLAS, OpenMP and MKL.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def limit_blas_threads(threads: int = 1) -> dict[str, str]:
    """Set every unset variable of :data:`BLAS_THREAD_VARIABLES` to ``threads``.

    Parameters
    ----------
    threads : int, default 1
        Threads per BLAS pool, >= 1.

    Returns
    -------
    dict
        The variables this call set, with their values (empty if the user set them all).
        If numpy was already imported the setting comes too late for this process (it
        still reaches subprocesses); this is not an error, the process just keeps the
        threads it has.

    Raises
    ------
    fem_plant.errors.InputError
        Naming ``threads`` if it is not a positive integer.
    """
    # not mpc.validation.is_integer: it imports numpy, which must come after the variables
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        from fem_plant.errors import InputError

        raise InputError(f"threads: expected a positive integer, got {threads!r}")
    changed = {}
    for name in BLAS_THREAD_VARIABLES:
        if name not in os.environ:
            os.environ[name] = changed[name] = str(threads)
    return changed
