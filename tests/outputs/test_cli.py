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
    from threadpoolctl import threadpool_info, threadpool_limits

    import cttm.cli

    seen = []
    monkeypatch.setattr(cttm.cli, "app", lambda: seen.append(
        [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]))
    with threadpool_limits(limits=2, user_api="blas"):
        cttm.cli.main()
        after = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    assert seen and seen[0] and all(n == 1 for n in seen[0])
    assert after and all(n == 2 for n in after)
