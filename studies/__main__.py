"""``python -m studies``: see :mod:`studies.cli`."""

import sys

from studies._blas import limit_blas_threads

limit_blas_threads()  # before numpy is imported (studies._blas)

from studies.cli import main  # noqa: E402

sys.exit(main())
