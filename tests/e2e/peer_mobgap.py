"""Mobilise-D's official pipeline (PyPI mobgap, MobilisedPipelineHealthy or Impaired) on IMU CSVs
of the mobgap-lab format, written in `gait analyze`'s JSON contract so `gait analyze-eval
--analyses DIR` scores it exactly like ours (the peer on the same data with the same metrics).

  python peer_mobgap.py DATA_DIR OUT_DIR

mobgap detects no final contacts and gives no stance/swing: those stay empty.
"""
import json, pathlib, sys, warnings

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from analysis_file import complete  # noqa: E402

warnings.filterwarnings("ignore")
import numpy as np
import pandas as pd
from mobgap.data import GaitDatasetFromData
from mobgap.pipeline import MobilisedPipelineHealthy, MobilisedPipelineImpaired

data_dir, out_dir = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
out_dir.mkdir(parents=True, exist_ok=True)
for imu in sorted(data_dir.glob("*.imu.csv")):
    name = imu.name[: -len(".imu.csv")]
    ref = json.loads(imu.with_name(f"{name}.reference.json").read_text().replace(": NaN", ": null"))
    part = ref["participant"]
    fs = float(ref.get("sampling_rate_hz", 100.0))
    d = np.genfromtxt(imu, delimiter=",", names=True)
    df = pd.DataFrame({"acc_x": d["acc_x_mps2"], "acc_y": d["acc_y_mps2"], "acc_z": d["acc_z_mps2"],
                       "gyr_x": np.degrees(d["gyr_x_rads"]), "gyr_y": np.degrees(d["gyr_y_rads"]),
                       "gyr_z": np.degrees(d["gyr_z_rads"])})
    ds = GaitDatasetFromData({(name,): {"LowerBack": df}}, fs,
                             {(name,): {"height_m": part["height_m"], "sensor_height_m": part["sensor_height_m"],
                                        "cohort": part["cohort"]}},
                             {(name,): {"measurement_condition": "laboratory"}}, index_cols=["trial"])
    healthy = part["cohort"] in ("HA", "COPD", "CHF")
    p = (MobilisedPipelineHealthy() if healthy else MobilisedPipelineImpaired()).safe_run(ds[0])
    events, steps, strides, bouts = [], [], [], []
    wbs = p.per_wb_parameters_
    for wb_id, wb in wbs.iterrows():
        bouts.append({"index": int(wb_id), "start_s": wb["start"] / fs, "end_s": wb["end"] / fs,
                      "n_steps": int(wb.get("n_raw_initial_contacts", 0)),
                      "cadence_steps_per_min": float(wb["cadence_spm"]),
                      "walking_speed_mps": float(wb["walking_speed_mps"]),
                      "stride_length_m": float(wb["stride_length_m"])})
    def wb_of(t):
        for b in bouts:
            if b["start_s"] - 1e-9 <= t <= b["end_s"] + 1e-9:
                return b["index"]
        return None
    ics = p.raw_ic_list_.reset_index()
    for gs, group in ics.groupby("gs_id"):
        times = [float(i) / fs for i in group["ic"]]
        sides = list(group["lr_label"])
        for t, s in zip(times, sides):
            b = wb_of(t)
            if b is not None:
                events.append({"t_s": t, "type": "initial_contact", "side": s, "bout": b})
        for a, b_ in zip(times, times[1:]):
            b = wb_of(a)
            if b is not None and wb_of(b_) == b:
                steps.append({"start_s": a, "end_s": b_, "duration_s": b_ - a, "bout": b})
    for _, s in p.per_stride_parameters_.reset_index().iterrows():
        t0, t1 = s["start"] / fs, s["end"] / fs
        b = wb_of(t0)
        if b is None:
            continue
        strides.append({"start_s": t0, "end_s": t1, "side": s["lr_label"], "length_m": float(s["stride_length_m"]),
                        "duration_s": float(s["stride_duration_s"]), "speed_mps": float(s["walking_speed_mps"]),
                        "stance_s": None, "swing_s": None, "bout": b})
    out = complete(software={"name": "mobgap", "version": type(p).__name__}, events=events, steps=steps,
                   strides=strides, bouts=bouts, duration_s=len(df) / fs, input_name=imu.name,
                   leg_length_m=float(part["sensor_height_m"]), method=type(p).__name__)
    (out_dir / f"{name}.json").write_text(json.dumps(out, allow_nan=False))
    print(name, len(events), "ICs", len(bouts), "WBs", flush=True)
