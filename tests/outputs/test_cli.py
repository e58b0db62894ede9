"""The command line: version, simulate/info, and one-line errors without tracebacks."""

from typer.testing import CliRunner

from cttm import __version__
from cttm.cli import app

runner = CliRunner()


def test_version_and_help():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and __version__ in result.output
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0 and "simulate" in result.output


def test_simulate_then_info(tmp_path):
    out = tmp_path / "ds"
    result = runner.invoke(app, ["simulate", "--out", str(out), "--subjects", "2", "--trials",
                                 "1", "--seed", "4"])
    assert result.exit_code == 0, result.output
    assert (out / "dataset.toml").is_file()
    assert (out / "sub-P02" / "trial-1" / "signals.parquet").is_file()
    assert "P02" in result.output and "give" in result.output
    result = runner.invoke(app, ["info", str(out)])
    assert result.exit_code == 0 and "50 channels at 20 Hz" in result.output


def test_errors_are_one_line_and_exit_one(tmp_path):
    result = runner.invoke(app, ["info", str(tmp_path / "missing")])
    assert result.exit_code == 1
    assert "no dataset.toml found" in result.output
    assert "Traceback" not in result.output


def test_plot_trial_writes_png(tmp_path):
    out = tmp_path / "trial.png"
    result = runner.invoke(app, ["plot-trial", "synthetic", "--out", str(out), "--stop-s", "10"])
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_console_script_runs_every_command_with_single_threaded_blas(monkeypatch):
    # A BLAS loaded before `main` (as when it is called from Python) is held at one thread
    # while the command runs, and given back its count after.
    import numpy  # noqa: F401  (loads numpy's BLAS)
    from threadpoolctl import threadpool_info, threadpool_limits

    import cttm.cli

    for name in cttm.cli.BLAS_THREAD_VARIABLES:  # main sets them; keep this process's
        monkeypatch.delenv(name, raising=False)
    seen = []
    monkeypatch.setattr(cttm.cli, "app", lambda: seen.append(
        [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]))
    with threadpool_limits(limits=2, user_api="blas"):
        cttm.cli.main()
        after = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    assert seen and seen[0] and all(n == 1 for n in seen[0])
    assert after and all(n == 2 for n in after)


def test_the_console_script_sets_blas_to_one_thread_before_numpy_and_scipy_load():
    # In a fresh process nothing has loaded BLAS when `main` starts (the libraries load
    # lazily), so a limit on loaded libraries alone would miss them: the thread variables
    # must be set first. numpy's and scipy's BLAS both end at one thread.
    import json
    import os
    import subprocess
    import sys

    probe = (
        "import json, sys\n"
        "import cttm.cli\n"
        "assert 'numpy' not in sys.modules\n"
        "def app():\n"
        "    import numpy, scipy.linalg, sklearn.linear_model  # noqa: F401\n"
        "    from threadpoolctl import threadpool_info\n"
        "    print(json.dumps([p['num_threads'] for p in threadpool_info()\n"
        "                      if p['user_api'] == 'blas']))\n"
        "cttm.cli.app = app\n"
        "cttm.cli.main()\n")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS",
                                                              "MKL_NUM_THREADS",
                                                              "BLIS_NUM_THREADS",
                                                              "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                         text=True, timeout=120, check=True).stdout
    threads = json.loads(out.strip().splitlines()[-1])
    assert threads and all(n == 1 for n in threads)
