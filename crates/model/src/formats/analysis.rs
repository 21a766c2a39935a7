//! `gait-analysis/1`: what `gait analyze --json` writes and `gait report` / `gait analyze-eval`
//! read. Times are seconds from the input's first sample (whose own time is `time_origin_s`).
//! Fields are in alphabetical order, as the file has them. Every field is required (a value
//! that was not measured is `null`, never left out) and an unknown field is an error, so a
//! misspelt key is refused with its name instead of read as a missing value.
use serde::{Deserialize, Serialize};

use crate::gait::Side;

/// The version tag of the format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum AnalysisFormat {
    #[default]
    #[serde(rename = "gait-analysis/1")]
    V1,
}

/// A value that may be unknown (`null`): a mean over nothing, a length not measured.
pub type Maybe = Option<f64>;

/// `Some` of a finite value, `None` of NaN or an infinity.
pub fn finite(v: f64) -> Maybe {
    v.is_finite().then_some(v)
}

/// Deserialises an `Option` that must be present (`null` allowed): serde would otherwise take a
/// missing field as `None`.
fn required<'de, D: serde::Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Option<T>, D::Error> {
    Option::deserialize(d)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisFile {
    pub bouts: Vec<BoutRecord>,
    pub duration_s: f64,
    pub events: Vec<EventRecord>,
    pub format: AnalysisFormat,
    /// The input's file name (never its folder).
    #[serde(deserialize_with = "required")]
    pub input: Option<String>,
    pub input_gaps: InputGaps,
    /// Contacts that make no reported bout, by reason.
    pub left_out_bouts: LeftOutBouts,
    pub parameters: Parameters,
    pub software: Software,
    pub steps: Vec<StepRecord>,
    pub strides: Vec<StrideRecord>,
    pub summary: SummaryRecord,
    pub time_origin_s: f64,
    pub turns: Vec<TurnRecord>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventType {
    InitialContact,
    FinalContact,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventRecord {
    pub bout: u64,
    pub side: Side,
    /// Share of the side vote that went to `side` (0.5–1; null: not given).
    #[serde(deserialize_with = "required")]
    pub side_confidence: Maybe,
    pub t_s: f64,
    #[serde(rename = "type")]
    pub kind: EventType,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepRecord {
    pub bout: u64,
    pub duration_s: f64,
    pub end_s: f64,
    #[serde(deserialize_with = "required")]
    pub heading_change_deg: Maybe,
    /// The step overlaps a turn.
    pub in_turn: bool,
    #[serde(deserialize_with = "required")]
    pub length_m: Maybe,
    #[serde(deserialize_with = "required")]
    pub pelvis_excursion_m: Maybe,
    /// The side of the contact that ends the step (the leading foot).
    pub side: Side,
    pub start_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrideRecord {
    pub bout: u64,
    #[serde(deserialize_with = "required")]
    pub double_support_s: Maybe,
    pub duration_s: f64,
    pub end_s: f64,
    #[serde(deserialize_with = "required")]
    pub length_m: Maybe,
    pub side: Side,
    #[serde(deserialize_with = "required")]
    pub speed_mps: Maybe,
    #[serde(deserialize_with = "required")]
    pub stance_s: Maybe,
    pub start_s: f64,
    #[serde(deserialize_with = "required")]
    pub swing_s: Maybe,
}

/// Mean, SD and count of a bout's values.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatRecord {
    #[serde(deserialize_with = "required")]
    pub mean: Maybe,
    pub n: usize,
    #[serde(deserialize_with = "required")]
    pub sd: Maybe,
}

/// A pelvis angle over the gait cycle of one foot (101 points, 0–100 %).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CycleRecord {
    /// `obliquity`, `tilt` or `rotation`.
    pub angle: String,
    pub cycles: usize,
    pub mean_deg: Vec<Maybe>,
    pub sd_deg: Vec<Maybe>,
    /// The foot whose initial contact starts the cycle.
    pub side: Side,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoutRecord {
    #[serde(deserialize_with = "required")]
    pub cadence_steps_per_min: Maybe,
    pub double_support_s: StatRecord,
    pub end_s: f64,
    pub index: u64,
    pub n_steps: usize,
    pub n_strides: usize,
    pub pelvis_cycle: Vec<CycleRecord>,
    pub stance_percent: StatRecord,
    pub stance_s: StatRecord,
    pub start_s: f64,
    #[serde(deserialize_with = "required")]
    pub step_length_asymmetry_percent: Maybe,
    pub step_length_m: StatRecord,
    #[serde(deserialize_with = "required")]
    pub step_time_asymmetry_percent: Maybe,
    #[serde(deserialize_with = "required")]
    pub step_time_cv_percent: Maybe,
    pub step_time_s: StatRecord,
    #[serde(deserialize_with = "required")]
    pub stride_length_m: Maybe,
    #[serde(deserialize_with = "required")]
    pub stride_length_sd_m: Maybe,
    pub stride_time_s: StatRecord,
    pub swing_s: StatRecord,
    /// Turns overlapping the bout.
    pub turns: usize,
    #[serde(deserialize_with = "required")]
    pub walking_speed_mps: Maybe,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurnRecord {
    /// Signed angle about the vertical, degrees (positive = to the left).
    pub angle_deg: f64,
    pub end_s: f64,
    pub index: u64,
    pub peak_rate_dps: f64,
    pub start_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputGaps {
    /// Samples filled by interpolation in gaps up to `max_gap_s`.
    pub interpolated_samples: u64,
    /// Longer gaps: each cut the analysis.
    pub long_gaps: u64,
    pub max_gap_s: f64,
    /// Samples the detector could not use (not finite, or not after the one before).
    pub skipped_samples: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeftOutBouts {
    /// The pelvis rose more than a walking step can.
    pub implausible_excursion: u64,
    /// Fewer steps than a bout needs.
    pub too_few_steps: u64,
    /// The sensor kept tilting: handled, not worn while walking.
    pub unsteady_posture: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parameters {
    /// The event detector's parameters, as the software that wrote the file names them.
    pub detector: serde_json::Value,
    pub leg_length_m: f64,
    /// The orientation filter, e.g. `basic-vqf`.
    pub orientation: String,
    pub step_length_exponent: f64,
    pub step_length_factor: f64,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Software {
    pub name: String,
    pub version: String,
}

/// The session's steady-state figures (each bout's first and last step left out).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SummaryRecord {
    #[serde(deserialize_with = "required")]
    pub cadence_steps_per_min: Maybe,
    pub n_bouts: usize,
    pub n_steady_steps: usize,
    pub n_steady_strides: usize,
    pub n_steps: usize,
    pub n_turns: usize,
    /// Shares of the reported initial contacts whose side confidence is ≥ 0.95, and < 0.9.
    #[serde(deserialize_with = "required")]
    pub side_confidence_high_percent: Maybe,
    #[serde(deserialize_with = "required")]
    pub side_confidence_low_percent: Maybe,
    /// How the session's one sign of the sides (which way is right) was decided: how many
    /// standard errors the inverted pendulum's forward agrees with the yaw rule's reading of
    /// the sway (with `--axes`: the axes'; < 0 says it is reversed); how sure the sign taken is;
    /// the share of initial contacts whose yaw rate's side (McCamley) agrees with their sway's
    /// as that reading has it; whether the sign taken is against that reading. Absent (null,
    /// false) in files of other tools and of versions before 2026-12-24.
    #[serde(default)]
    pub side_pendulum_z: Maybe,
    #[serde(default)]
    pub side_sign_certainty: Maybe,
    #[serde(default)]
    pub side_yaw_rule_agreement_percent: Maybe,
    #[serde(default)]
    pub sides_against_yaw_rule: bool,
    #[serde(deserialize_with = "required")]
    pub stance_percent: Maybe,
    #[serde(deserialize_with = "required")]
    pub step_length_m: Maybe,
    #[serde(deserialize_with = "required")]
    pub step_time_cv_percent: Maybe,
    #[serde(deserialize_with = "required")]
    pub step_time_s: Maybe,
    #[serde(deserialize_with = "required")]
    pub stride_length_m: Maybe,
    #[serde(deserialize_with = "required")]
    pub stride_time_s: Maybe,
    #[serde(deserialize_with = "required")]
    pub swing_percent: Maybe,
    #[serde(deserialize_with = "required")]
    pub walking_speed_mps: Maybe,
    pub walking_time_s: f64,
}

impl AnalysisFile {
    /// Reads a file's bytes; the error names the field that is missing, unknown or malformed.
    pub fn from_slice(bytes: &[u8]) -> Result<AnalysisFile, serde_json::Error> {
        serde_json::from_slice(bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn minimal() -> serde_json::Value {
        serde_json::json!({
            "bouts": [], "duration_s": 1.0, "events": [{"bout": 1, "side": "left",
            "side_confidence": null, "t_s": 0.5, "type": "initial_contact"}],
            "format": "gait-analysis/1", "input": null,
            "input_gaps": {"interpolated_samples": 0, "long_gaps": 0, "max_gap_s": 1.0, "skipped_samples": 0},
            "left_out_bouts": {"implausible_excursion": 0, "too_few_steps": 0, "unsteady_posture": 0},
            "parameters": {"detector": {}, "leg_length_m": 1.0, "orientation": "basic-vqf",
                "step_length_exponent": 1.0, "step_length_factor": 1.0},
            "software": {"name": "x", "version": "1"}, "steps": [], "strides": [],
            "summary": {"cadence_steps_per_min": null, "n_bouts": 0, "n_steady_steps": 0,
                "n_steady_strides": 0, "n_steps": 0, "n_turns": 0, "side_confidence_high_percent": null,
                "side_confidence_low_percent": null, "side_pendulum_z": null,
                "side_sign_certainty": null, "side_yaw_rule_agreement_percent": null,
                "sides_against_yaw_rule": false, "stance_percent": null, "step_length_m": null,
                "step_time_cv_percent": null, "step_time_s": null, "stride_length_m": null,
                "stride_time_s": null, "swing_percent": null, "walking_speed_mps": null,
                "walking_time_s": 0.0},
            "time_origin_s": 0.0, "turns": []
        })
    }

    fn read(v: &serde_json::Value) -> Result<AnalysisFile, String> {
        AnalysisFile::from_slice(&serde_json::to_vec(v).unwrap()).map_err(|e| e.to_string())
    }

    #[test]
    fn written_and_read_by_the_same_type() {
        let file = read(&minimal()).unwrap();
        assert_eq!(file.events[0].side, Side::Left);
        assert_eq!(file.events[0].side_confidence, None);
        let again = serde_json::to_value(&file).unwrap();
        assert_eq!(again, minimal());
    }

    /// A file written before the side sign's fields (or by another tool) still reads: they are
    /// null and false.
    #[test]
    fn a_file_without_the_side_sign_reads() {
        let mut v = minimal();
        let summary = v["summary"].as_object_mut().unwrap();
        for k in [
            "side_pendulum_z",
            "side_sign_certainty",
            "side_yaw_rule_agreement_percent",
            "sides_against_yaw_rule",
        ] {
            summary.remove(k);
        }
        let file = read(&v).unwrap();
        assert_eq!(file.summary.side_pendulum_z, None);
        assert!(!file.summary.sides_against_yaw_rule);
    }

    #[test]
    fn a_missing_or_misspelt_field_is_an_error_naming_it() {
        let mut v = minimal();
        v["events"][0]
            .as_object_mut()
            .unwrap()
            .remove("side_confidence");
        let err = read(&v).unwrap_err();
        assert!(err.contains("missing field `side_confidence`"), "{err}");
        let mut v = minimal();
        v["summary"]["cadence_spm"] = 1.0.into();
        let err = read(&v).unwrap_err();
        assert!(err.contains("unknown field `cadence_spm`"), "{err}");
        let mut v = minimal();
        v["format"] = "gait-analysis/2".into();
        let err = read(&v).unwrap_err();
        assert!(err.contains("gait-analysis/2"), "{err}");
    }
}
