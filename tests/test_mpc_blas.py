"""One BLAS thread for the entry points (studies._blas, issue 13 section 1: the paper job's
single 4-9 ms MPC steps came from OpenBLAS worker threads spinning on 2 cores).

The thread count is read when numpy loads, so what is checked is the order: ``import
studies`` loads no numpy, ``python -m studies`` sets the variables before its CLI (and numpy)
is imported, and a variable the user set is kept. Subprocesses: the test process has numpy.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from fem_plant.errors import InputError
from studies._blas import BLAS_THREAD_VARIABLES, limit_blas_threads


def _python(code: str, **env: str) -> str:
    clean = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}
    out = subprocess.run(
        [sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_import_studies_loads_no_numpy() -> None:
    # otherwise python -m studies would size the BLAS pools before __main__ runs
    assert _python("import sys, studies; print('numpy' in sys.modules)") == "False"


def test_studies_entry_point_sets_one_thread_before_numpy() -> None:
    code = (
        "import os, runpy, sys\n"
        "sys.argv = ['studies', '--help']\n"
        "try:\n"
        "    runpy.run_module('studies', run_name='__main__')\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print([os.environ.get(v) for v in {BLAS_THREAD_VARIABLES!r}])"
    )
    assert _python(code).splitlines()[-1] == "['1', '1', '1']"


def test_installed_command_sets_one_thread_before_numpy() -> None:
    # flexlink-studies is studies.__main__:run (pyproject): importing that module loads no
    # numpy, and run() sets the variables before it imports the CLI
    code = (
        "import os, sys\n"
        "import studies.__main__ as entry\n"
        "print('numpy' in sys.modules)\n"
        "try:\n"
        "    entry.run(['--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print([os.environ.get(v) for v in {BLAS_THREAD_VARIABLES!r}])"
    )
    lines = _python(code).splitlines()
    assert lines[0] == "False"
    assert lines[-1] == "['1', '1', '1']"


def test_user_setting_is_kept() -> None:
    code = (
        "import os\n"
        "from studies._blas import limit_blas_threads\n"
        "print(sorted(limit_blas_threads()), os.environ['OPENBLAS_NUM_THREADS'])"
    )
    assert _python(code, OPENBLAS_NUM_THREADS="3") == "['MKL_NUM_THREADS', 'OMP_NUM_THREADS'] 3"


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "1"])
def test_bad_thread_count(bad: object) -> None:
    with pytest.raises(InputError, match="threads"):
        limit_blas_threads(bad)  # type: ignore[arg-type]
