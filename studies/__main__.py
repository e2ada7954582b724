"""``python -m studies`` and the installed ``flexlink-studies`` command: see :mod:`studies.cli`."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from studies._blas import limit_blas_threads


def run(argv: Sequence[str] | None = None) -> int:
    """Limit BLAS to one thread, before numpy is imported (:mod:`studies._blas`; importing
    this module loads no numpy), then run :func:`studies.cli.main`; returns its exit status.
    Both entry points come through here."""
    limit_blas_threads()
    from studies.cli import main

    return main(argv)


if __name__ == "__main__":
    sys.exit(run())
