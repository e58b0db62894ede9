"""Manifest → dataset folder: TOML and CSV manifests, XDF markers or ELAN/TSV labels,
and clear errors for unknown streams, missing labels, outside events, mismatched clocks."""


import numpy as np
import pytest

pytest.importorskip("pyxdf", reason="pyxdf (extra [xdf]) is not installed")

from xdf_writer import XdfWriter

from cttm.data.importer import import_manifest, read_manifest
from cttm.data.tables import load_dataset
from cttm.exceptions import DataError, DatasetFormatError


def session_xdf(path, *, seed, markers=True, t0=1000.0, n_s=10.0):
    rng = np.random.default_rng(seed)
    w = XdfWriter()
    emg = w.add_stream("Myo", "EMG", "float32", 100.0, labels=["e1", "e2"])
    imu = w.add_stream("Imu", "IMU", "double64", 50.0, labels=["gx"])
    t_emg = t0 + np.arange(int(n_s * 100)) / 100.0
    t_imu = t0 + np.arange(int(n_s * 50)) / 50.0
    w.samples(emg, t_emg, rng.normal(size=(t_emg.size, 2)))
    w.samples(imu, t_imu, rng.normal(size=(t_imu.size, 1)))
    if markers:
        mrk = w.add_stream("Turns", "Markers", "string", 0.0)
        w.samples(mrk, t0 + np.array([1.0, 2.0, 4.0, 5.5]),
                  ["give_start", "give_end", "keep_start", "keep_end"])
    return w.save(path)


def test_toml_manifest_with_xdf_markers_and_tsv_labels(tmp_path):
    session_xdf(tmp_path / "a.xdf", seed=0)
    session_xdf(tmp_path / "b.xdf", seed=1, markers=False)
    (tmp_path / "b.tsv").write_text(
        "onset\tduration\ttrial_type\n0.5\t1\tREQ\n3\t1.5\tOP\n6\t1\tREQ\n")
    (tmp_path / "m.toml").write_text(
        'name = "study"\nstreams = ["EMG", "IMU"]\n[label_map]\nREQ = "give"\nOP = "keep"\n'
        'give = "give"\nkeep = "keep"\n'
        '[[sessions]]\nxdf = "a.xdf"\nsubject = "S1"\ntrial = 1\nstreams = ["EMG", "IMU", '
        '"Markers"]\n'
        '[[sessions]]\nxdf = "b.xdf"\nannotations = "b.tsv"\nsubject = "S2"\ntrial = 1\n'
        'offset_s = 0.5\n'
    )
    summary = import_manifest(tmp_path / "m.toml", tmp_path / "out")
    assert summary.sessions[["subject", "give", "keep"]].values.tolist() == [
        ["S1", 1, 1], ["S2", 2, 1]]
    assert summary.channel_names == ("Myo.e1", "Myo.e2", "Imu.gx")
    ds = load_dataset(tmp_path / "out")
    assert ds.name == "study" and ds.recordings[0].sample_rate_hz == 20.0
    np.testing.assert_allclose(ds.annotations[1].onset_s, [1.0, 3.5, 6.5])
    events, _ = ds.segment()
    assert events.counts() == {"give": 3, "keep": 2}
    assert summary.n_events == 5


def test_csv_manifest(tmp_path):
    session_xdf(tmp_path / "a.xdf", seed=0)
    (tmp_path / "m.csv").write_text(
        "xdf,annotations,subject,trial,offset_s,streams\na.xdf,,P1,2,,Myo;Turns\n")
    man = read_manifest(tmp_path / "m.csv")
    assert man.sessions[0].streams == ("Myo", "Turns") and man.sessions[0].trial == 2
    summary = import_manifest(man, tmp_path / "out", signal_format="csv")
    assert summary.sessions["give"].tolist() == [1]
    assert (tmp_path / "out" / "sub-P1" / "trial-2" / "signals.csv").is_file()


def test_unknown_stream_names_the_session_and_available_streams(tmp_path):
    session_xdf(tmp_path / "a.xdf", seed=0)
    (tmp_path / "m.csv").write_text("xdf,subject,streams\na.xdf,P1,EEG\n")
    with pytest.raises(DataError, match=r"m.csv row 2: .*no stream named or typed 'EEG'.*'Myo'"):
        import_manifest(tmp_path / "m.csv", tmp_path / "out")


def test_missing_labels(tmp_path):
    session_xdf(tmp_path / "a.xdf", seed=0, markers=False)
    (tmp_path / "m.csv").write_text("xdf,subject\na.xdf,P1\n")
    with pytest.raises(DataError, match="row 2: no annotation file given and no marker"):
        import_manifest(tmp_path / "m.csv", tmp_path / "out")
    (tmp_path / "e.tsv").write_text("onset\tduration\ttrial_type\n")
    (tmp_path / "n.csv").write_text("xdf,annotations,subject\na.xdf,e.tsv,P1\n")
    with pytest.raises(DataError, match="no give/keep events found"):
        import_manifest(tmp_path / "n.csv", tmp_path / "out")


def test_events_outside_the_recording_and_mismatched_clocks(tmp_path):
    session_xdf(tmp_path / "a.xdf", seed=0, markers=False)
    (tmp_path / "e.tsv").write_text(
        "onset\tduration\ttrial_type\n1\t1\tgive\n9.5\t2\tkeep\n")
    (tmp_path / "m.csv").write_text("xdf,annotations,subject\na.xdf,e.tsv,P1\n")
    with pytest.raises(DataError, match=r"1 of 2 events lie outside the recording .*keep event"):
        import_manifest(tmp_path / "m.csv", tmp_path / "out")
    (tmp_path / "ok.tsv").write_text("onset\tduration\ttrial_type\n1\t1\tgive\n3\t2\tkeep\n")
    (tmp_path / "ms.csv").write_text("xdf,annotations,subject,offset_s\na.xdf,ok.tsv,P1,2000\n")
    with pytest.raises(DataError, match="all 2 events .* the clocks do not match"):
        import_manifest(tmp_path / "ms.csv", tmp_path / "out")


def test_manifest_format_errors(tmp_path):
    (tmp_path / "m.csv").write_text("file,subject\na.xdf,P1\n")
    with pytest.raises(DatasetFormatError, match=r"missing column\(s\) \['xdf'\]"):
        read_manifest(tmp_path / "m.csv")
    (tmp_path / "m.toml").write_text('name = "x"\n')
    with pytest.raises(DatasetFormatError, match=r"no \[\[sessions\]\]"):
        read_manifest(tmp_path / "m.toml")
    (tmp_path / "o.csv").write_text("xdf,subject,offset_s\na.xdf,P1,2 s\n")
    with pytest.raises(DatasetFormatError, match="offset_s '2 s' is not a number"):
        read_manifest(tmp_path / "o.csv")
    with pytest.raises(DatasetFormatError, match="manifest not found"):
        read_manifest(tmp_path / "none.toml")


def test_import_and_agreement_commands(tmp_path):
    import typer
    from typer.testing import CliRunner

    from cttm.cli.data import agreement_command, import_command

    app = typer.Typer()
    app.command("import")(import_command)
    app.command("agreement")(agreement_command)
    session_xdf(tmp_path / "a.xdf", seed=0)
    (tmp_path / "m.csv").write_text("xdf,subject,streams\na.xdf,P1,Myo;Turns\n")
    runner = CliRunner()
    result = runner.invoke(app, ["import", str(tmp_path / "m.csv"), "--out", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output
    assert "P1" in result.output and (tmp_path / "o" / "dataset.toml").is_file()
    (tmp_path / "a.tsv").write_text("onset\tduration\ttrial_type\n1\t1\tgive\n3\t1\tkeep\n")
    (tmp_path / "b.tsv").write_text("onset\tduration\ttrial_type\n1\t1\tgive\n3\t0.5\tkeep\n")
    result = runner.invoke(app, ["agreement", str(tmp_path / "a.tsv"), str(tmp_path / "b.tsv")])
    assert result.exit_code == 0, result.output
    # 80 samples: p_o = 70/80, p_e = (20·20 + 20·10 + 40·50)/80² → κ = 0.789
    assert "Cohen's κ = 0.789" in result.output and "87.5 %" in result.output
    bad = runner.invoke(app, ["import", str(tmp_path / "none.csv"), "--out", str(tmp_path)])
    assert bad.exit_code == 1 and "manifest not found" in bad.output


def test_a_session_video_reaches_the_dataset_manifest(tmp_path):
    from cttm.data.tables import read_toml

    session_xdf(tmp_path / "a.xdf", seed=0)
    session_xdf(tmp_path / "b.xdf", seed=1)
    (tmp_path / "a.webm").write_bytes(b"\x1a\x45\xdf\xa3")
    (tmp_path / "m.toml").write_text(
        'streams = ["EMG", "Markers"]\n'
        '[[sessions]]\nxdf = "a.xdf"\nsubject = "S1"\nvideo = "a.webm"\n'
        'video_offset_s = -1.25\n'
        '[[sessions]]\nxdf = "b.xdf"\nsubject = "S2"\n')
    import_manifest(tmp_path / "m.toml", tmp_path / "out")
    trials = read_toml(tmp_path / "out" / "dataset.toml")["trials"]
    assert trials[0]["video"] == "../a.webm" and trials[0]["video_offset_s"] == -1.25
    assert (tmp_path / "out" / trials[0]["video"]).resolve() == (tmp_path / "a.webm").resolve()
    assert "video" not in trials[1]
    assert len(load_dataset(tmp_path / "out").recordings) == 2  # the loader ignores it
    (tmp_path / "m.toml").write_text(
        '[[sessions]]\nxdf = "a.xdf"\nsubject = "S1"\nvideo = "none.mp4"\n')
    with pytest.raises(DatasetFormatError, match="video 'none.mp4' not found"):
        read_manifest(tmp_path / "m.toml")
    (tmp_path / "m.toml").write_text(
        '[[sessions]]\nxdf = "a.xdf"\nsubject = "S1"\nvideo = "a.webm"\n'
        'video_offset_s = "soon"\n')
    with pytest.raises(DatasetFormatError, match="video_offset_s 'soon' is not a number"):
        read_manifest(tmp_path / "m.toml")
