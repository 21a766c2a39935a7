"""The Python package against the command line on the same files: the same analysis, the same
orientation, the same errors. GAIT_BIN is the `gait` executable (default: the repository's
target/debug/gait, which CI builds first)."""
import json
import os
import pathlib
import subprocess

import numpy as np
import pandas as pd
import pytest

import gait_lab

REPO = pathlib.Path(__file__).resolve().parents[2]
WALK_CSV = REPO / "recordings" / "lab-walk.imu.csv"
WALK_MCAP = REPO / "recordings" / "lab-walk.mcap"
AXES = "x=up,y=right,z=forward"


def gait(*args):
    binary = os.environ.get("GAIT_BIN", str(REPO / "target" / "debug" / "gait"))
    if not pathlib.Path(binary).exists():
        if os.environ.get("GAIT_REQUIRE_ALL"):
            pytest.fail(f"GAIT_REQUIRE_ALL is set but {binary} is missing")
        pytest.skip(f"{binary} not built (cargo build --bins)")
    return subprocess.run([binary, *map(str, args)], check=True, capture_output=True, text=True)


def test_analyze_equals_the_command_line(tmp_path):
    out = tmp_path / "cli.json"
    gait("analyze", WALK_CSV, "--axes", AXES, "--leg-length", "0.964", "--json", out)
    cli = json.loads(out.read_text())
    a = gait_lab.analyze(pd.read_csv(WALK_CSV), axes=AXES, leg_length=0.964)
    ours = a.document
    # The command line names its input file; in memory there is none.
    assert cli.pop("input") == WALK_CSV.name and ours.pop("input") is None
    assert ours == cli
    assert len(a.strides) == len(cli["strides"]) > 5
    assert {"start_s", "length_m", "speed_mps", "stance_s"} <= set(a.strides.columns)
    assert a.summary.loc[0, "n_bouts"] == 1
    assert set(a.pelvis_cycles["angle"]) == {"obliquity", "tilt", "rotation"}


def test_analyze_file_is_gait_analyze_file(tmp_path):
    out = tmp_path / "cli.json"
    gait("analyze", WALK_MCAP, "--axes", AXES, "--leg-length", "0.964", "--json", out)
    a = gait_lab.analyze_file(WALK_MCAP, axes=AXES, leg_length=0.964)
    assert a.document == json.loads(out.read_text())


def test_analyze_file_picks_a_unit_by_device():
    # The walk is unit lb01's: picking it changes nothing, another unit is refused by name.
    whole = gait_lab.analyze_file(WALK_MCAP, axes=AXES, leg_length=0.964)
    lb01 = gait_lab.analyze_file(WALK_MCAP, axes=AXES, leg_length=0.964, device="lb01")
    assert lb01.document == whole.document
    with pytest.raises(ValueError, match="no IMU stream of unit lb07"):
        gait_lab.analyze_file(WALK_MCAP, axes=AXES, leg_length=0.964, device="lb07")


def test_arrays_and_a_rate_give_the_same_analysis():
    df = pd.read_csv(WALK_CSV)
    from_frame = gait_lab.analyze(df, axes=AXES, leg_length=0.964)
    acc = df[["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]].to_numpy()
    gyr = df[["gyr_x_rads", "gyr_y_rads", "gyr_z_rads"]].to_numpy()
    from_arrays = gait_lab.analyze(acc, gyr, t=df["t_s"].to_numpy(), axes=AXES, leg_length=0.964)
    assert from_arrays.document == from_frame.document
    # The file is sampled at 100 Hz: numbering the samples gives the same contacts.
    numbered = gait_lab.analyze(acc, gyr, fs=100.0, axes=AXES, leg_length=0.964)
    assert np.allclose(numbered.events["t_s"], from_frame.events["t_s"], atol=1e-6)


def test_orientation_equals_the_command_line(tmp_path):
    out = tmp_path / "q.csv"
    gait("orientation", WALK_CSV, "--axes", AXES, "--csv", out)
    cli = pd.read_csv(out)
    ours = gait_lab.orientation(pd.read_csv(WALK_CSV), axes=AXES)
    assert len(ours) == len(cli)
    assert np.array_equal(ours.to_numpy(), cli.to_numpy())


def test_read_recording_decodes_every_message():
    topics = gait_lab.read_recording(WALK_MCAP)
    imu = topics["gait/lb01/imu/calibrated"]
    assert len(imu) == 1246
    assert {"acc_mps2.z", "gyr_radps.x", "stamp_s", "log_time_ns"} <= set(imu.columns)
    assert (imu["stamp_s"].diff().dropna() > 0).all()
    assert abs(imu["acc_mps2.z"].median() - 9.81) < 0.5


def test_errors_are_the_command_lines():
    df = pd.read_csv(WALK_CSV)
    in_g = df.copy()
    for c in ["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]:
        in_g[c] = in_g[c] / 9.80665
    with pytest.raises(ValueError, match="look like g: multiply by 9.80665"):
        gait_lab.analyze(in_g, leg_length=0.964)
    with pytest.raises(ValueError, match="not a rotation"):
        gait_lab.analyze(df, axes="x=up,y=left,z=forward", leg_length=0.964)
    with pytest.raises(ValueError, match="leg-length"):
        gait_lab.analyze(df, leg_length=5.0)
    with pytest.raises(ValueError, match="n × 3"):
        gait_lab.analyze(np.zeros((10, 2)), np.zeros((10, 3)), fs=100.0)
    with pytest.raises(ValueError, match="not after the previous sample"):
        gait_lab.analyze(df.iloc[::-1], leg_length=0.964)


def test_noise_of_white_noise():
    rng = np.random.default_rng(1)
    sigma, fs = 0.01, 100.0
    curve, terms = gait_lab.noise(rng.normal(0.0, sigma, 200_000), fs)
    # White noise of σ per sample at fs: random walk σ / √fs at τ = 1 s.
    assert abs(terms["random_walk"] / (sigma / np.sqrt(fs)) - 1) < 0.1
    assert (curve["tau_s"] > 0).all()


def test_the_tables_load_in_pandas_with_every_field_of_the_json(tmp_path):
    tables, out = tmp_path / "tables", tmp_path / "a.json"
    gait("analyze", WALK_CSV, "--axes", AXES, "--leg-length", "0.964", "--json", out, "--csv", tables)
    doc = json.loads(out.read_text())
    text_columns = {"type", "side", "status", "angle"}
    for name, key in [("events", "events"), ("steps", "steps"), ("strides", "strides"),
                      ("bouts", "bouts"), ("turns", "turns"), ("pelvis_cycles", None)]:
        frame = pd.read_csv(tables / f"{name}.csv")
        for column, dtype in frame.dtypes.items():
            if column not in text_columns and len(frame):
                assert dtype.kind in "iufb", f"{name}.csv {column}: {dtype}"
        if key is None:
            continue
        assert len(frame) >= len(doc[key])
        for field in (doc[key][0] if doc[key] else {}):
            flat = field if field != "index" else ("bout" if key == "bouts" else "turn")
            if field == "pelvis_cycle":
                continue
            stats = [f"{field}_{s}" for s in ("mean", "sd", "n")]
            assert flat in frame.columns or all(s in frame.columns for s in stats), f"{name}.csv lacks {field}"
    # One key name for the bout in every table.
    for name in ["events", "steps", "strides", "bouts", "pelvis_cycles"]:
        assert "bout" in pd.read_csv(tables / f"{name}.csv").columns
    # Values rounded to what the sensor resolves (no 0.9199999999999999).
    raw = (tables / "strides.csv").read_text()
    assert all(len(x.split(".")[1]) <= 4 for x in raw.replace("\n", ",").split(",") if "." in x)
