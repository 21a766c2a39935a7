"""Completes another tool's results into a gait-analysis/1 file, the contract `gait analyze --json`
writes and `gait analyze-eval --analyses` / `gait report` read: every field present (`null` for
what the tool does not measure), so the strict reader accepts it. Used by peer_mobgap.py and
peer_skdh.py."""
import math

STAT = {"mean": None, "n": 0, "sd": None}


def _clean(x):
    """Strict JSON: NaN and infinities become null."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


def _with(defaults, record):
    unknown = set(record) - set(defaults)
    if unknown:
        raise ValueError(f"fields not in gait-analysis/1: {sorted(unknown)}")
    return {**defaults, **record}


def complete(*, software, events, steps, strides, bouts, duration_s, input_name=None,
             leg_length_m=None, method=None):
    """A whole gait-analysis/1 document from lists of partial records."""
    events = [_with({"bout": 0, "side": "unknown", "side_confidence": None, "t_s": None,
                     "type": "initial_contact"}, e) for e in events]
    steps = [_with({"bout": 0, "duration_s": None, "end_s": None, "heading_change_deg": None,
                    "in_turn": False, "length_m": None, "pelvis_excursion_m": None,
                    "side": "unknown", "start_s": None}, s) for s in steps]
    strides = [_with({"bout": 0, "double_support_s": None, "duration_s": None, "end_s": None,
                      "length_m": None, "side": "unknown", "speed_mps": None, "stance_s": None,
                      "start_s": None, "swing_s": None}, s) for s in strides]
    bout_defaults = {"cadence_steps_per_min": None, "end_s": None, "index": 0, "n_steps": 0,
                     "n_strides": 0, "pelvis_cycle": [], "start_s": None,
                     "step_length_asymmetry_percent": None, "step_time_asymmetry_percent": None,
                     "step_time_cv_percent": None, "stride_length_m": None,
                     "stride_length_sd_m": None, "turns": 0, "walking_speed_mps": None}
    for k in ("double_support_s", "stance_percent", "stance_s", "step_length_m", "step_time_s",
              "stride_time_s", "swing_s"):
        bout_defaults[k] = dict(STAT)
    bouts = [_with(bout_defaults, b) for b in bouts]
    n_steps = sum(b["n_steps"] for b in bouts)
    doc = {
        "bouts": bouts, "duration_s": duration_s, "events": events, "format": "gait-analysis/1",
        "input": input_name,
        "input_gaps": {"interpolated_samples": 0, "long_gaps": 0, "max_gap_s": 0.0,
                       "skipped_samples": 0},
        "left_out_bouts": {"implausible_excursion": 0, "too_few_steps": 0, "unsteady_posture": 0},
        "parameters": {"detector": {"method": method or software["name"]},
                       "leg_length_m": leg_length_m if leg_length_m is not None else 0.0,
                       "orientation": "", "step_length_exponent": 1.0, "step_length_factor": 1.0},
        "software": software, "steps": steps, "strides": strides,
        "summary": {"cadence_steps_per_min": None, "n_bouts": len(bouts), "n_steady_steps": 0,
                    "n_steady_strides": 0, "n_steps": n_steps, "n_turns": 0,
                    "side_confidence_high_percent": None, "side_confidence_low_percent": None,
                    "stance_percent": None, "step_length_m": None, "step_time_cv_percent": None,
                    "step_time_s": None, "stride_length_m": None, "stride_time_s": None,
                    "swing_percent": None, "walking_speed_mps": None, "walking_time_s": 0.0},
        "time_origin_s": 0.0, "turns": [],
    }
    return _clean(doc)
