"""Recordings in the Mobilise-D Matlab format (a `data.mat` with an `infoForAlgo.mat` beside it:
mobgap's example data, the Mobilise-D technical validation study on Zenodo, record 13899386) to
the format `gait analyze` and `gait analyze-eval` read (`../shared/data/README.md`): one
`NAME.imu.csv` (lower-back unit, SI units; NAME holds the study's pseudonymous participant code,
as the data do) and one `NAME.reference.json` (INDIP and Stereophoto
walking bouts) per test and trial.

  python mobilised_to_lab.py SRC_DIR OUT_DIR [--bouts micro|continuous]

Every `data.mat` under SRC_DIR is read. The participant is named by the two folders above it
(`HA/001/data.mat` -> `HA-001`; in the validation study's `CHF/3001/Laboratory/data.mat` the
folder of the condition is skipped); NAME is `PARTICIPANT_TEST_TRIAL`. The bouts are the
references' `MicroWB`s (as in `../shared/data/mobgap-lab`) or, with `--bouts continuous`, their
`ContinuousWalkingPeriod`s (mobgap's default "wb" level). Reference times are put on the unit's
clock: the Matlab references count a time t as the 1-based sample t * fs (mobgap's loader
subtracts one sample alike), so they come out one sample earlier than the raw values — which
`../shared/data/mobgap-lab` keeps. Only numpy and scipy: an independent reader, not mobgap's
loader. Axes as Mobilise-D mounts the unit: `gait analyze --axes x=up,y=right,z=forward`.
"""
import argparse, json, math, pathlib, sys

import numpy as np
import scipy.io as sio

G = 9.80665  # the units store acceleration in g
CONDITIONS = {"Laboratory", "Free-living"}
TESTS = {
    "Test4": "timed up and go",
    "Test5": "straight walk, comfortable speed",
    "Test6": "straight walk, slow speed",
    "Test7": "straight walk, fast speed",
    "Test8": "L-test",
    "Test9": "surface test",
    "Test10": "hallway test",
    "Test11": "simulated daily activities",
}
AXES = ("x = inferior->superior (up), y = medio-lateral, z = posterior->anterior; right-handed; "
        "at rest acc_x ~ +9.81")


def load(path):
    try:
        return sio.loadmat(str(path), squeeze_me=True, struct_as_record=False, mat_dtype=True)
    except (OSError, ValueError, NotImplementedError, sio.matlab.MatReadError) as e:
        raise ValueError(f"not a readable Matlab file ({e})") from e


def fields(s):
    return getattr(s, "_fieldnames", [])


def as_list(v):
    """A Matlab value as a list: squeeze_me makes a one-element array a scalar, an empty one []."""
    if isinstance(v, np.ndarray):
        return list(v) if v.ndim else [v.item()]
    return [v]


def number(v):
    """A finite float, or None (the references mark what they could not measure with NaN)."""
    v = float(v)
    return v if math.isfinite(v) else None


def participant(info):
    def get(k):
        return getattr(info, k) if k in fields(info) else None

    aid = get("WalkingAid_01")
    cm_to_m = lambda v: None if v is None or number(v) is None else float(v) / 100
    return {
        "sensor_height_m": cm_to_m(get("SensorHeight")),
        "height_m": cm_to_m(get("Height")),
        "weight_kg": get("Weight"),
        "handedness": {"L": "left", "R": "right"}.get(get("Handedness")),
        "foot_length_cm": get("FootSize"),
        "indip_data_used": get("INDIP_DataUsed"),
        "sensor_attachment_su": get("SensorAttachment_SU"),
        "sensor_type_su": get("SensorType_SU"),
        "walking_aid_used": None if aid is None else bool(aid),
    }


def bouts(standard, level):
    """A reference's walking bouts on the unit's clock (seconds from the trial's first sample).

    The Matlab references count a time t as the 1-based sample t · fs (as mobgap's loader reads
    them: its `-= 1` on every start and contact), so sample k (1-based) is at (k - 1) / fs here.
    """
    fs = float(standard.Fs)

    def at(seconds):
        return None if number(seconds) is None else round(float(seconds) - 1 / fs, 6)

    def at_sample(k):
        return None if number(k) is None else round((float(k) - 1) / fs, 6)

    def same_length(what, *columns):
        if len({len(c) for c in columns}) > 1:
            raise ValueError(f"{level} at {wb.Start} s: {what} of different lengths {[len(c) for c in columns]}")
        return columns

    out = []
    for wb in as_list(getattr(standard, level, [])):
        if not fields(wb):
            continue
        contacts = lambda ev, lr: [
            {"t_s": at(t), "side": str(s).lower()}
            for t, s in zip(*same_length(f"{ev} and {lr}", as_list(getattr(wb, ev)), as_list(getattr(wb, lr))))
        ]
        ics = np.asarray(wb.Stride_InitialContacts, dtype=float).reshape(-1, 2)
        # INDIP gives a stride's contacts as samples, Stereophoto as seconds: whichever reading puts
        # more strides' starts on the bout's contact times (mobgap tells them apart alike).
        events = np.array([float(t) for t in as_list(wb.InitialContact_Event)])
        events = events[np.isfinite(events)]
        starts = ics[np.isfinite(ics[:, 0]), 0]
        on_contacts = lambda seconds: sum(np.abs(events - a).min() < 1e-6 for a in seconds) if len(events) else 0
        if on_contacts(starts) > on_contacts(starts / fs):
            ics = ics * fs
        per_stride = lambda k: [number(v) for v in as_list(getattr(wb, k))]
        columns = [per_stride(k) for k in
                   ("Stride_Length", "Stride_Duration", "Stride_Speed", "Stance_Duration", "Swing_Duration")]
        strides = [
            {"start_s": at_sample(a), "end_s": at_sample(b),
             "length_m": length, "duration_s": duration, "speed_mps": speed, "stance_s": stance,
             "swing_s": swing}
            for (a, b), length, duration, speed, stance, swing in zip(*same_length("the stride columns", ics, *columns))
        ]
        out.append({
            "start_s": at(wb.Start), "end_s": at(wb.End),
            "n_strides": None if number(wb.NumberStrides) is None else int(wb.NumberStrides),
            "cadence_steps_per_min": number(wb.Cadence),
            "walking_speed_mps": number(wb.WalkingSpeed),
            "avg_stride_length_m": number(wb.AverageStrideLength),
            "initial_contacts": contacts("InitialContact_Event", "InitialContact_LeftRight"),
            "final_contacts": contacts("FinalContact_Event", "FinalContact_LeftRight"),
            "strides": strides,
            "step_durations_s": [number(v) for v in as_list(wb.Step_Duration)],
        })
    return out


def trials(node, path=()):
    """Every (names, trial) below a struct: a trial is what holds the unit's data (`SU`)."""
    if "SU" in fields(node):
        yield path, node
        return
    for name in fields(node):
        yield from trials(getattr(node, name), path + (name,))


def convert(data_mat, out_dir, level):
    folder = data_mat.parent
    if folder.name in CONDITIONS:
        folder = folder.parent
    who = f"{folder.parent.name}-{folder.name}"
    info = load(data_mat.with_name("infoForAlgo.mat"))["infoForAlgo"]
    written = []
    for names, trial in trials(load(data_mat)["data"]):
        name = "_".join((who,) + names[1:])  # names[0] is the time measure
        unit = getattr(trial.SU, "LowerBack", None)
        if unit is None or "Acc" not in fields(unit) or "Gyr" not in fields(unit):
            print(f"skipped {name}: no lower-back accelerometer and gyroscope", file=sys.stderr)
            continue
        acc, gyr = np.asarray(unit.Acc, float) * G, np.radians(np.asarray(unit.Gyr, float))
        fs = float(unit.Fs.Acc) if fields(unit.Fs) else float(unit.Fs)
        t = np.arange(len(acc)) / fs
        part = out_dir / f"{name}.imu.csv.part"  # no half-written file under the final name
        np.savetxt(part, np.column_stack([t, acc, gyr]), delimiter=",", comments="",
                   header="t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads",
                   fmt=["%.10g"] + ["%.9g"] * 6)
        part.rename(out_dir / f"{name}.imu.csv")
        systems = {}
        for system in ("INDIP", "Stereophoto"):
            standard = getattr(trial.Standards, system, None) if "Standards" in fields(trial) else None
            systems[system] = {"walking_bouts": [] if standard is None else bouts(standard, level)}
        meta = getattr(info, names[0])
        reference = {
            "trial": name, "sampling_rate_hz": fs, "participant": {**participant(meta), "cohort": folder.parent.name},
            "test": TESTS.get(names[1], names[1]) if len(names) > 1 else None, "axes": AXES, "systems": systems,
        }
        part = out_dir / f"{name}.reference.json.part"
        part.write_text(json.dumps(reference, indent=1, allow_nan=False))
        part.rename(out_dir / f"{name}.reference.json")
        written.append(name)
    return written


def main():
    args = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    args.add_argument("src", type=pathlib.Path, help="folder searched for data.mat files")
    args.add_argument("out", type=pathlib.Path, help="folder for NAME.imu.csv and NAME.reference.json")
    args.add_argument("--bouts", choices=["micro", "continuous"], default="micro",
                      help="the references' MicroWB (default) or ContinuousWalkingPeriod bouts")
    a = args.parse_args()
    level = {"micro": "MicroWB", "continuous": "ContinuousWalkingPeriod"}[a.bouts]
    files = sorted(a.src.glob("**/data.mat"))
    if not files:
        sys.exit(f"error: no data.mat under {a.src}")
    a.out.mkdir(parents=True, exist_ok=True)
    for data_mat in files:
        if not data_mat.with_name("infoForAlgo.mat").is_file():
            sys.exit(f"error: {data_mat} has no infoForAlgo.mat beside it (the participant's height and sensor height)")
        try:
            names = convert(data_mat, a.out, level)
        except (ValueError, AttributeError, KeyError) as e:
            sys.exit(f"error: {data_mat}: {e}")
        for name in names:
            print(name)


if __name__ == "__main__":
    main()
