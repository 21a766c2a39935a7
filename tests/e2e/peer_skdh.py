"""scikit-digital-health's lumbar gait pipeline (PyPI scikit-digital-health: the LightGBM gait
classifier `PredictGaitLumbarLgbm`, then `GaitLumbar` with its defaults) on IMU CSVs of the
mobgap-lab format, written in `gait analyze`'s JSON contract so `gait analyze-eval --analyses DIR`
scores it exactly like ours (a second peer on the same data with the same metrics).

  python peer_skdh.py DATA_DIR OUT_DIR [--all-walking]

`--all-walking` skips the classifier and declares the whole recording walking (skdh's
`gait_pred=True`): its classifier works on 3-s windows with 8-s bouts at least, made for days of
free living, and finds little in a lab trial.

skdh labels no side (every contact is `unknown`); a final contact is its initial contact plus the
stance time skdh reports for it. Leg length: the participant's `sensor_height_m`, as for ours.
"""
import json, pathlib, sys, warnings

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from analysis_file import complete  # noqa: E402

warnings.filterwarnings("ignore")
import numpy as np
from skdh.context import PredictGaitLumbarLgbm
from skdh.gait import GaitLumbar

EPOCH = 1.7e9  # skdh wants Unix times; the CSVs count from 0

data_dir, out_dir = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
all_walking = "--all-walking" in sys.argv[3:]
out_dir.mkdir(parents=True, exist_ok=True)


def finite(x):
    x = float(x)
    return x if np.isfinite(x) else None


for imu in sorted(data_dir.glob("*.imu.csv")):
    name = imu.name[: -len(".imu.csv")]
    ref = json.loads(imu.with_name(f"{name}.reference.json").read_text().replace(": NaN", ": null"))
    fs = float(ref.get("sampling_rate_hz", 100.0))
    leg = float(ref["participant"]["sensor_height_m"])
    d = np.genfromtxt(imu, delimiter=",", names=True)
    t = d["t_s"] + EPOCH
    acc = np.c_[d["acc_x_mps2"], d["acc_y_mps2"], d["acc_z_mps2"]] / 9.81  # skdh takes g
    gyr = np.c_[d["gyr_x_rads"], d["gyr_y_rads"], d["gyr_z_rads"]]
    if all_walking:
        given = {"gait_pred": True}
    else:
        found = PredictGaitLumbarLgbm().predict(time=t, accel=acc, fs=fs)
        given = {"gait_bouts": np.c_[found["Gait Bout Start Index"], found["Gait Bout Stop Index"]].astype(int)}
    events, steps, strides, bouts = [], [], [], []
    if all_walking or len(given["gait_bouts"]):
        r = GaitLumbar(day_window=None).predict(time=t, accel=acc, gyro=gyr, fs=fs, leg_length=leg, **given)
        r = r[0] if isinstance(r, tuple) else r
        ic = np.asarray(r.get("IC Timestamp", []), float) - EPOCH
        bout_n = np.asarray(r.get("Bout N", []))
        col = lambda k: np.asarray(r[k], float)
        for n in np.unique(bout_n):
            rows = np.flatnonzero(bout_n == n)
            times = ic[rows]
            bouts.append({"index": int(n), "start_s": float(times.min()), "end_s": float(times.max()),
                          "n_steps": int(len(rows)),
                          # skdh's own bout figures are the means of its per-contact values
                          "cadence_steps_per_min": finite(np.nanmean(col("cadence")[rows])),
                          "walking_speed_mps": finite(np.nanmean(col("gait speed")[rows])),
                          "stride_length_m": finite(np.nanmean(col("stride length")[rows]))})
            for j, i in enumerate(rows):
                events.append({"t_s": float(ic[i]), "type": "initial_contact", "side": "unknown", "bout": int(n)})
                stance = finite(col("stance time")[i])
                if stance is not None:
                    events.append({"t_s": float(ic[i]) + stance, "type": "final_contact", "side": "unknown",
                                   "bout": int(n)})
                if j + 1 < len(rows):
                    a, b = float(ic[i]), float(ic[rows[j + 1]])
                    steps.append({"start_s": a, "end_s": b, "duration_s": b - a, "bout": int(n)})
                dur = finite(col("stride time")[i])
                if dur is not None and j + 2 < len(rows):
                    strides.append({"start_s": float(ic[i]), "end_s": float(ic[rows[j + 2]]), "side": "unknown",
                                    "length_m": finite(col("stride length")[i]), "duration_s": dur,
                                    "speed_mps": finite(col("gait speed")[i]), "stance_s": stance,
                                    "swing_s": finite(col("swing time")[i]), "bout": int(n)})
    events.sort(key=lambda e: e["t_s"])
    out = complete(software={"name": "scikit-digital-health", "version": "GaitLumbar"}, events=events,
                   steps=steps, strides=strides, bouts=bouts, duration_s=len(t) / fs, input_name=imu.name,
                   leg_length_m=leg, method="GaitLumbar")
    (out_dir / f"{name}.json").write_text(json.dumps(out, allow_nan=False))
    print(name, sum(e["type"] == "initial_contact" for e in events), "ICs", len(bouts), "bouts", flush=True)
