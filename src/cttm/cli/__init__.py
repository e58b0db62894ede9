"""The `cttm` command line: parses arguments into configs and calls the library.

No logic lives here; every command is a thin wrapper over a library function, and every
CTTMError becomes one red line on stderr and exit status 1 (no traceback). One module per
help panel registers its commands on the shared Typer app of `cttm.cli._common`:
`data` (Data), `evaluate` and `ablation` (Evaluate), `deploy` (Deploy), `live` (Live) and
`study` (Study).
"""

from __future__ import annotations

import importlib
import sys

from cttm.cli._common import app, console, err_console

# Command modules register their commands on the shared app when imported; this order is
# the order of the commands and help panels in `cttm --help`.
PANEL_MODULES = ("data", "evaluate", "ablation", "deploy", "live", "study")
for _name in PANEL_MODULES:
    importlib.import_module(f"cttm.cli.{_name}")

__all__ = ["app", "console", "err_console", "main"]

# Read by OpenBLAS, MKL and BLIS when they load (numpy and scipy load them lazily, after
# `main` starts): one thread unless the user set a count (see cttm._parallel).
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


def main() -> None:  # the console-script entry point
    import os

    # Every command fits or runs small models: BLAS at one thread (see cttm._parallel),
    # set before any BLAS loads, and held for any library already loaded.
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    from cttm._parallel import single_thread_blas

    with single_thread_blas():
        app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
