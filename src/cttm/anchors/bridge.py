"""The bridge to aeon, which runs in an environment of its own (.venv-aeon).

aeon 1.6 requires numba < 0.64 while cttm runs numba 0.68, so aeon cannot be imported
here. `run_task` runs the stand-alone script `_aeon_worker.py` with that environment's
Python in a fresh process (``python -I``: no user site, no PYTHONPATH, so cttm's own
packages are never on its path) and exchanges one request with it through a temporary
folder: ``request.json`` and ``input.npz`` in, ``output.npz`` and ``response.json`` out.
Arrays are written with `numpy.savez` and read with ``allow_pickle=False``, every other
value is JSON: nothing is unpickled on either side. The worker runs with one thread (as the
evaluation's folds do) and is stopped after `timeout_s`.

The environment is found at ``$CTTM_AEON_PYTHON`` (a Python executable), else at
``.venv-aeon/bin/python`` in the cttm source tree (where ``make anchors`` builds it), else
in the current folder. Where none exists, every call is an OptionalDependencyError that
says how to build it.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from cttm.exceptions import ConfigError, DataError, OptionalDependencyError

__all__ = ["AEON_REQUIREMENT", "PROTOCOL", "aeon_python", "aeon_versions", "run_task"]

PROTOCOL = 1
AEON_REQUIREMENT = "aeon==1.6.0 with numba<0.64"
ENV_VARIABLE = "CTTM_AEON_PYTHON"
WORKER = Path(__file__).with_name("_aeon_worker.py")
# One thread in the worker, as in every fold of the evaluation (cttm._parallel).
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                     "NUMBA_NUM_THREADS")
DEFAULT_TIMEOUT_S = 6 * 3600.0


def _candidates() -> list[Path]:
    source_root = Path(__file__).resolve().parents[3]  # src/cttm/anchors → repository
    found = [source_root / ".venv-aeon" / "bin" / "python",
             Path.cwd() / ".venv-aeon" / "bin" / "python"]
    return list(dict.fromkeys(found))


def aeon_python(required: bool = True) -> Path | None:
    """The Python of the aeon environment, or None (`required=False`) where there is none.

    Raises
    ------
    OptionalDependencyError
        When `required` and no environment is found; the message says how to build one.
    """
    given = os.environ.get(ENV_VARIABLE)
    if given:
        path = Path(given)
        if path.is_file() and os.access(path, os.X_OK):
            return path
        if not required:
            return None
        raise OptionalDependencyError(
            f"${ENV_VARIABLE} is {given!r}, which is not an executable Python. Point it at "
            f"the Python of an environment with {AEON_REQUIREMENT}, or unset it and run "
            "`make anchors` in the cttm repository.")
    for path in _candidates():
        if path.is_file() and os.access(path, os.X_OK):
            return path
    if not required:
        return None
    looked = ", ".join(str(p) for p in _candidates())
    raise OptionalDependencyError(
        f"The methods 'minirocket' and 'teaser' run aeon in its own environment "
        f"(.venv-aeon: {AEON_REQUIREMENT}, as aeon needs an older numba than cttm), and "
        f"there is none (looked at {looked}). Create it with `make anchors` in the cttm "
        f"repository, or set ${ENV_VARIABLE} to the Python of such an environment.")


def _check_arrays(arrays: Mapping[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for name, value in arrays.items():
        arr = np.asarray(value)
        if arr.dtype.kind not in "biuf":
            raise ConfigError(f"The array {name!r} sent to the aeon worker has dtype "
                              f"{arr.dtype}; only numbers cross the boundary.")
        out[name] = arr
    return out


def run_task(task: str, params: Mapping[str, Any], arrays: Mapping[str, Any], *,
             timeout_s: float = DEFAULT_TIMEOUT_S,
             python: str | Path | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Run one task of the aeon worker and return its arrays and its response.

    Parameters
    ----------
    task : str
        A task of `_aeon_worker.TASKS` ('versions', 'minirocket_fit',
        'minirocket_decision', 'teaser').
    params : mapping
        JSON values.
    arrays : mapping of str to array-like
        Numeric arrays (no objects: nothing is pickled).
    timeout_s : float
        The worker is stopped after this many seconds (a DataError then).
    python : path, optional
        The Python to run the worker with; default `aeon_python()`.

    Returns
    -------
    arrays : dict of str to ndarray
    response : dict
        The worker's response.json (``versions`` of aeon, numba, numpy, scikit-learn).

    Raises
    ------
    OptionalDependencyError
        No aeon environment.
    DataError
        The worker failed (its exception type and message are given), timed out, or
        answered outside the protocol.
    """
    exe = Path(python) if python is not None else aeon_python()
    checked = _check_arrays(arrays)
    request = {"protocol": PROTOCOL, "task": task, "params": dict(params)}
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env.update({k: "1" for k in _THREAD_VARIABLES})
    with tempfile.TemporaryDirectory(prefix="cttm-aeon-") as folder:
        root = Path(folder)
        (root / "request.json").write_text(json.dumps(request), encoding="utf-8")
        np.savez(root / "input.npz", **checked)  # type: ignore[arg-type]
        try:
            proc = subprocess.run([str(exe), "-I", str(WORKER), str(root)], env=env,
                                  capture_output=True, text=True, timeout=timeout_s,
                                  check=False)
        except subprocess.TimeoutExpired:
            raise DataError(f"The aeon worker (task {task!r}) ran past {timeout_s:g} s and "
                            "was stopped.") from None
        except OSError as exc:
            raise OptionalDependencyError(
                f"The aeon environment's Python {exe} cannot be run ({exc}). Rebuild it "
                "with `make anchors`.") from None
        response_path = root / "response.json"
        if not response_path.is_file() and proc.returncode < 0:
            raise DataError(f"The aeon worker (task {task!r}) was stopped by signal "
                            f"{-proc.returncode} before it answered.")
        if not response_path.is_file():
            tail = (proc.stderr or "").strip().splitlines()[-3:]
            raise DataError(f"The aeon worker (task {task!r}) exited with status "
                            f"{proc.returncode} without a response: {' | '.join(tail)}. Is "
                            f"{exe} an environment with {AEON_REQUIREMENT} (`make anchors`)?")
        try:
            response = json.loads(response_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise DataError(f"The aeon worker's response is not JSON ({exc}).") from None
        if not isinstance(response, dict) or response.get("protocol") != PROTOCOL:
            raise DataError(f"The aeon worker answered outside protocol {PROTOCOL}: "
                            f"{str(response)[:200]}.")
        if not response.get("ok"):
            if response.get("error_type") in ("ImportError", "ModuleNotFoundError"):
                raise OptionalDependencyError(
                    f"The aeon environment's Python {exe} cannot import what the worker "
                    f"needs ({response.get('error', '')}). Rebuild it: rm -rf .venv-aeon && "
                    f"make anchors ({AEON_REQUIREMENT}).")
            error = DataError(f"The aeon worker (task {task!r}) failed: "
                              f"{response.get('error_type', 'Error')}: "
                              f"{response.get('error', '')}")
            if response.get("traceback"):
                error.add_note(f"Worker traceback:\n{response['traceback']}")
            raise error
        out_path = root / "output.npz"
        if not out_path.is_file():
            raise DataError(f"The aeon worker (task {task!r}) wrote no output.npz.")
        with np.load(out_path, allow_pickle=False) as data:
            out = {k: np.array(data[k]) for k in data.files}
    return out, response


@lru_cache(maxsize=4)
def _versions(python: str) -> tuple[tuple[str, str], ...]:
    _, response = run_task("versions", {}, {}, python=python, timeout_s=600.0)
    return tuple(sorted(response.get("versions", {}).items()))


def aeon_versions(python: str | Path | None = None) -> dict[str, str]:
    """aeon, numba, numpy and scikit-learn versions of the aeon environment (one run)."""
    exe = Path(python) if python is not None else aeon_python()
    return dict(_versions(str(exe)))

