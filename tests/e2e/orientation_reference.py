"""Reference orientation filters from independent implementations, for the agreement tests.

  python orientation_reference.py input OUT.csv            # synthetic IMU CSV (shared format, with mag)
  python orientation_reference.py run FILTER IN.csv OUT.csv [--beta B] [--kp K] [--ki K]

FILTER: madgwick-imu, madgwick-marg, mahony-imu, mahony-marg (Python `ahrs` 0.4),
basic-vqf-6d, basic-vqf-9d (PyPI `vqf`, the authors' C++ BasicVQF). Each filter starts from the
identity and is updated with every sample, including the first; output t_s,q_w,q_x,q_y,q_z.
"""
import argparse
import csv

import numpy as np


def make_input(path, n=1000, fs=100.0, seed=7):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    # Angular velocity: a few sinusoids per axis (up to ~4 rad/s), never exactly zero.
    gyr = np.stack([
        1.5 * np.sin(2 * np.pi * 0.4 * t + 0.3) + 0.8 * np.sin(2 * np.pi * 1.7 * t),
        1.0 * np.sin(2 * np.pi * 0.7 * t + 1.1) + 0.5 * np.sin(2 * np.pi * 2.3 * t + 0.2),
        2.0 * np.sin(2 * np.pi * 0.3 * t + 2.0) + 0.3 * np.sin(2 * np.pi * 3.1 * t),
    ], axis=1) + rng.normal(0, 0.01, (n, 3))
    # True orientation by integration; measurements in sensor axes with noise and accelerations.
    q = np.array([1.0, 0.0, 0.0, 0.0])
    acc = np.zeros((n, 3))
    mag = np.zeros((n, 3))
    g = np.array([0.0, 0.0, 9.81])
    field = np.array([0.0, 20.0, -40.0])
    for i in range(n):
        w = gyr[i]
        angle = np.linalg.norm(w) / fs
        axis = w / np.linalg.norm(w)
        dq = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
        q = quat_mult(q, dq)
        q /= np.linalg.norm(q)
        r = quat_to_matrix(q)
        lin = 2.0 * np.array([np.sin(2 * np.pi * 1.1 * t[i]), np.cos(2 * np.pi * 0.9 * t[i]), 0.5])
        acc[i] = r.T @ (g + lin) + rng.normal(0, 0.05, 3)
        mag[i] = r.T @ field + rng.normal(0, 0.5, 3)
    with open(path, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["t_s", "acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyr_x_rads", "gyr_y_rads",
                      "gyr_z_rads", "mag_x_ut", "mag_y_ut", "mag_z_ut"])
        for i in range(n):
            out.writerow([repr(float(t[i]))] + [repr(float(v)) for v in (*acc[i], *gyr[i], *mag[i])])


def quat_mult(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


def quat_to_matrix(q):
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def read(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    col = lambda names: np.array([[float(r[n]) for n in names] for r in rows])
    t = col(["t_s"])[:, 0]
    acc = col(["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"])
    gyr = col(["gyr_x_rads", "gyr_y_rads", "gyr_z_rads"])
    mag = col(["mag_x_ut", "mag_y_ut", "mag_z_ut"]) if "mag_x_ut" in rows[0] else None
    return t, acc, gyr, mag


def run(name, t, acc, gyr, mag, fs, beta, kp, ki):
    q = np.array([1.0, 0.0, 0.0, 0.0])
    out = np.zeros((len(t), 4))
    if name.startswith("basic-vqf"):
        from vqf import BasicVQF
        f = BasicVQF(1.0 / fs)
        r = f.updateBatch(np.ascontiguousarray(gyr), np.ascontiguousarray(acc),
                          np.ascontiguousarray(mag) if name.endswith("9d") else None)
        return r["quat9D"] if name.endswith("9d") else r["quat6D"]
    from ahrs.filters import Madgwick, Mahony
    if name.startswith("madgwick"):
        f = Madgwick(frequency=fs, gain=beta)
    else:
        f = Mahony(frequency=fs, k_P=kp, k_I=ki)
    for i in range(len(t)):
        if name.endswith("marg"):
            q = f.updateMARG(q, gyr=gyr[i], acc=acc[i], mag=mag[i])
        else:
            q = f.updateIMU(q, gyr=gyr[i], acc=acc[i])
        out[i] = q
    return out


def main():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    i = sub.add_parser("input")
    i.add_argument("out")
    r = sub.add_parser("run")
    r.add_argument("filter")
    r.add_argument("input")
    r.add_argument("out")
    r.add_argument("--fs", type=float, default=100.0)
    r.add_argument("--beta", type=float, default=0.1)
    r.add_argument("--kp", type=float, default=0.5)
    r.add_argument("--ki", type=float, default=0.0)
    a = p.parse_args()
    if a.cmd == "input":
        make_input(a.out)
        return
    t, acc, gyr, mag = read(a.input)
    q = run(a.filter, t, acc, gyr, mag, a.fs, a.beta, a.kp, a.ki)
    with open(a.out, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["t_s", "q_w", "q_x", "q_y", "q_z"])
        for ti, qi in zip(t, q):
            out.writerow([repr(float(ti))] + [repr(float(v)) for v in qi])


if __name__ == "__main__":
    main()
