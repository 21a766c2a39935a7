"""The mobgap-lab trials walked FACTOR times slower along the same paths (the steps as long, the
cadence and speed FACTOR times lower), with their references' times, durations, cadences and
speeds rescaled, so `gait analyze-eval OUT_DIR` scores the analysis of a slower walker against
the same ground truth.

  python slowed_trials.py DATA_DIR FACTOR OUT_DIR

The kinematic acceleration (each accelerometer column less its Gaussian low-pass of σ = 0.5 s,
which keeps gravity and posture) scales by 1 / FACTOR², the angular velocity by 1 / FACTOR, at the
same sampling rate (linear interpolation). The same transformation as `csv_slowed` of the
end-to-end tests; a first-order model: the tilt's oscillation in the low-pass is not rescaled.
"""
import json, math, pathlib, sys

import numpy as np

data_dir, factor, out_dir = pathlib.Path(sys.argv[1]), float(sys.argv[2]), pathlib.Path(sys.argv[3])
out_dir.mkdir(parents=True, exist_ok=True)

TIMES = {"t_s", "start_s", "end_s", "duration_s", "stance_s", "swing_s"}
RATES = {"speed_mps", "walking_speed_mps", "cadence_steps_per_min"}


def gaussian(x, sigma):
    half = math.ceil(4 * sigma)
    k = np.exp(-np.arange(-half, half + 1) ** 2 / (2 * sigma * sigma))
    return np.convolve(x, k, "same") / np.convolve(np.ones_like(x), k, "same")


def rescaled(o, key=None):
    if isinstance(o, dict):
        return {k: rescaled(v, k) for k, v in o.items()}
    if isinstance(o, list):
        return [rescaled(v, key) for v in o]
    if isinstance(o, (int, float)) and not isinstance(o, bool):
        if key in TIMES or key == "step_durations_s":
            return o * factor
        if key in RATES:
            return o / factor
    return o


for csv in sorted(data_dir.glob("*.imu.csv")):
    header = csv.open().readline().strip().split(",")
    d = np.loadtxt(csv, delimiter=",", skiprows=1)
    t = d[:, 0]
    dt = (t[-1] - t[0]) / (len(t) - 1)
    for c, name in enumerate(header):
        if name.startswith("acc_"):
            low = gaussian(d[:, c], 0.5 / dt)
            d[:, c] = low + (d[:, c] - low) / factor**2
        elif name.startswith("gyr_"):
            d[:, c] /= factor
    slow_t = np.arange(0, (len(t) - 1) * factor + 1) * dt
    out = np.column_stack(
        [slow_t] + [np.interp(slow_t, (t - t[0]) * factor, d[:, c]) for c in range(1, d.shape[1])]
    )
    np.savetxt(out_dir / csv.name, out, delimiter=",", header=",".join(header), comments="", fmt="%.6g")
    reference = csv.with_name(csv.name.replace(".imu.csv", ".reference.json"))
    if reference.exists():
        r = json.loads(reference.read_text())
        slow = rescaled({k: v for k, v in r.items() if k != "sampling_rate_hz"})
        slow["sampling_rate_hz"] = r["sampling_rate_hz"]
        (out_dir / reference.name).write_text(json.dumps(slow))
    print(csv.name)
