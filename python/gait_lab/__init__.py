"""The gait lab in Python: the same cores as ``gait analyze``, on arrays in memory.

One IMU on the lower back (accelerometer in m/s², gyroscope in rad/s, optionally magnetometer
in µT) in, the clinical spatio-temporal gait parameters and pelvis angles out, as pandas
DataFrames whose column names carry their units (as the command line's CSVs do)::

    import pandas as pd, gait_lab
    df = pd.read_csv("walk.imu.csv")                # t_s, acc_*_mps2, gyr_*_rads[, mag_*_ut]
    a = gait_lab.analyze(df, axes="x=up,y=right,z=forward", leg_length=0.95)
    a.strides[["start_s", "side", "length_m", "speed_mps"]]
    a.summary

``analyze`` also takes arrays: ``analyze(acc, gyr, fs=100)`` or ``t=`` (seconds). The result
is what ``gait analyze --json`` writes for the same samples (``gait-analysis/1``; ``document``
holds it whole). ``read_recording`` gives a DataFrame per topic of an MCAP recording,
``orientation`` the filter's quaternions, ``noise`` the Allan deviation of a unit at rest.
Errors are ``ValueError`` with the command line's messages.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Dict, Optional

import numpy as np
import pandas as pd

from . import _gait_lab

__all__ = ["analyze", "analyze_file", "Analysis", "read_recording", "orientation", "noise", "__version__"]
__version__ = _gait_lab.__version__

_ACC = ["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]
_GYR = ["gyr_x_rads", "gyr_y_rads", "gyr_z_rads"]
_MAG = ["mag_x_ut", "mag_y_ut", "mag_z_ut"]


def _triples(x, what: str) -> bytes:
    a = np.ascontiguousarray(np.asarray(x, dtype="<f8"))
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{what}: expected an n × 3 array (x, y, z per sample), got shape {a.shape}")
    return a.tobytes()


def _floats(x, what: str) -> bytes:
    a = np.ascontiguousarray(np.asarray(x, dtype="<f8"))
    if a.ndim != 1:
        raise ValueError(f"{what}: expected a 1-D array, got shape {a.shape}")
    return a.tobytes()


def _samples(acc, gyr, t, mag):
    """acc may be a DataFrame in the shared IMU CSV format; else arrays."""
    if isinstance(acc, pd.DataFrame):
        frame = acc
        missing = [c for c in _ACC + _GYR if c not in frame.columns]
        if missing:
            raise ValueError(
                "missing column(s) " + ", ".join(missing)
                + "; an IMU DataFrame needs acc_x_mps2, acc_y_mps2, acc_z_mps2, gyr_x_rads, gyr_y_rads, gyr_z_rads"
            )
        acc_a, gyr_a = frame[_ACC].to_numpy(), frame[_GYR].to_numpy()
        if t is None and "t_s" in frame.columns:
            t = frame["t_s"].to_numpy()
        if mag is None and all(c in frame.columns for c in _MAG):
            mag = frame[_MAG].to_numpy()
        return acc_a, gyr_a, t, mag
    if gyr is None:
        raise ValueError("give gyr (rad/s, n × 3) with acc, or one DataFrame with both")
    return acc, gyr, t, mag


def _bytes_of(acc, gyr, t, mag):
    acc, gyr, t, mag = _samples(acc, gyr, t, mag)
    return (
        _triples(acc, "acc"),
        _triples(gyr, "gyr"),
        None if t is None else _floats(t, "t"),
        None if mag is None else _triples(mag, "mag"),
    )


def _flat_bouts(bouts: list) -> pd.DataFrame:
    rows = []
    for b in bouts:
        row = {}
        for k, v in b.items():
            if k == "pelvis_cycle":
                continue
            if isinstance(v, dict):  # a statistic: mean, sd, n
                for s, x in v.items():
                    row[f"{k}_{s}"] = x
            else:
                row[k] = v
        rows.append(row)
    return pd.DataFrame(rows)


def _cycles(bouts: list) -> pd.DataFrame:
    rows = []
    for b in bouts:
        for c in b.get("pelvis_cycle", []):
            for pct, (m, sd) in enumerate(zip(c["mean_deg"], c["sd_deg"])):
                rows.append({"bout": b["index"], "angle": c["angle"], "side": c["side"],
                             "cycles": c["cycles"], "percent": pct, "mean_deg": m, "sd_deg": sd})
    return pd.DataFrame(rows, columns=["bout", "angle", "side", "cycles", "percent", "mean_deg", "sd_deg"])


def _frame(records: list, columns: list) -> pd.DataFrame:
    return pd.DataFrame(records, columns=columns) if not records else pd.DataFrame(records)


@dataclass
class Analysis:
    """One analysis: the ``gait-analysis/1`` document and its tables."""

    document: Dict[str, Any]
    events: pd.DataFrame = field(init=False)
    steps: pd.DataFrame = field(init=False)
    strides: pd.DataFrame = field(init=False)
    bouts: pd.DataFrame = field(init=False)
    turns: pd.DataFrame = field(init=False)
    pelvis_cycles: pd.DataFrame = field(init=False)
    summary: pd.DataFrame = field(init=False)

    def __post_init__(self):
        d = self.document
        self.events = _frame(d["events"], ["t_s", "type", "side", "side_confidence", "bout"])
        self.steps = _frame(d["steps"], ["start_s", "end_s", "side", "duration_s", "length_m",
                                         "pelvis_excursion_m", "heading_change_deg", "in_turn", "bout"])
        self.strides = _frame(d["strides"], ["start_s", "end_s", "side", "length_m", "duration_s",
                                             "speed_mps", "stance_s", "swing_s", "double_support_s", "bout"])
        self.bouts = _flat_bouts(d["bouts"])
        self.turns = _frame(d["turns"], ["index", "start_s", "end_s", "angle_deg", "peak_rate_dps"])
        self.pelvis_cycles = _cycles(d["bouts"])
        self.summary = pd.DataFrame([d["summary"]])

    def to_json(self) -> str:
        """The document as ``gait analyze --json`` writes it (one line)."""
        return json.dumps(self.document)


def analyze(acc, gyr=None, *, fs: Optional[float] = None, t=None, mag=None,
            axes: Optional[str] = None, leg_length: Optional[float] = None,
            height: Optional[float] = None, step_factor: Optional[float] = None,
            algorithm: str = "basic-vqf", use_mag: bool = False, published: bool = False) -> Analysis:
    """``gait analyze`` of one recording in memory.

    acc, gyr: n × 3 arrays (m/s², rad/s) in the sensor's axes — or one DataFrame with the
    shared IMU CSV's columns (``t_s``, ``acc_*_mps2``, ``gyr_*_rads``, optionally ``mag_*_ut``).
    fs (Hz) numbers the samples (sample n at n / fs); else t gives their times in seconds.
    axes: where each sensor axis points, e.g. ``"x=up,y=right,z=forward"`` (needed for the
    pelvis angles only). leg_length: the sensor's height above the floor standing, m (or
    height: the patient's, m).
    """
    a, g, tt, m = _bytes_of(acc, gyr, t, mag)
    text = _gait_lab.analyze_json(a, g, t=tt, fs=fs, mag=m, axes=axes, leg_length=leg_length,
                                  height=height, step_factor=step_factor, algorithm=algorithm,
                                  use_mag=use_mag, published=published)
    return Analysis(json.loads(text))


def analyze_file(path, *, fs: Optional[float] = None, axes: Optional[str] = None,
                 device: Optional[str] = None,
                 leg_length: Optional[float] = None, height: Optional[float] = None,
                 step_factor: Optional[float] = None, algorithm: str = "basic-vqf",
                 use_mag: bool = False, published: bool = False) -> Analysis:
    """``gait analyze FILE`` (a recording or an IMU CSV), in memory: exactly what
    ``gait analyze FILE --json`` writes. ``device``: the unit to analyse in a recording of
    several (``gait analyze --device``)."""
    text = _gait_lab.analyze_file_json(str(path), fs=fs, axes=axes, device=device,
                                       leg_length=leg_length,
                                       height=height, step_factor=step_factor,
                                       algorithm=algorithm, use_mag=use_mag, published=published)
    return Analysis(json.loads(text))


def orientation(acc, gyr=None, *, fs: Optional[float] = None, t=None, mag=None,
                axes: Optional[str] = None, algorithm: str = "basic-vqf", use_mag: bool = False,
                published: bool = False) -> pd.DataFrame:
    """``gait orientation``: the orientation of each sample (``t_s, q_w, q_x, q_y, q_z``; sensor →
    earth with earth z up, or body → earth with ``axes``)."""
    a, g, tt, m = _bytes_of(acc, gyr, t, mag)
    raw = _gait_lab.orientation_bytes(a, g, t=tt, fs=fs, mag=m, axes=axes, algorithm=algorithm,
                                      use_mag=use_mag, published=published)
    values = np.frombuffer(bytes(raw), dtype="<f8").reshape(-1, 5)
    return pd.DataFrame(values, columns=["t_s", "q_w", "q_x", "q_y", "q_z"])


def noise(values, fs: float, *, taus: str = "decade"):
    """``gait noise`` of one axis of a unit at rest: the overlapping Allan deviation (a DataFrame
    of ``tau_s``, ``oadev``, ``terms``) and the noise terms (a dict: random walk at τ = 1 s, bias
    instability = floor / 0.664, rate random walk at τ = 3 s, in the values' unit)."""
    d = json.loads(_gait_lab.allan_json(_floats(values, "values"), float(fs), taus=taus))
    curve = pd.DataFrame({"tau_s": d["tau_s"], "oadev": d["oadev"], "terms": d["terms"]})
    return curve, d["noise_terms"]


def read_recording(path) -> Dict[str, pd.DataFrame]:
    """Every topic of an MCAP recording as a DataFrame, decoded with the schemas in the file;
    nested fields become dotted columns (``acc_mps2.x``), with ``log_time_ns``,
    ``publish_time_ns`` and ``stamp_s`` (the measurement time, Unix seconds)."""
    topics = json.loads(_gait_lab.recording_json(str(path)))
    return {topic: pd.json_normalize(messages) for topic, messages in topics.items()}
