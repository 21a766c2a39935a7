//! The reference files (`*.reference.json`: each system's walking bouts with their contacts and
//! strides) and the analyses scored against them (`gait-analysis/1`, ours or another tool's).
use gait_events::{EventKind, Side};
use gait_model::formats::AnalysisFile;

use crate::pipeline::Analysis;

/// An analysis from a gait-analysis/1 file (what `gait analyze --json` writes; other tools'
/// results written in it are scored the same way).
pub fn analysis_from_file(file: &AnalysisFile) -> Analysis {
    use gait_model::formats::analysis::EventType;
    use gait_model::{Bout, GaitEvent, Stat, Step, Stride};
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let mut a = Analysis {
        time_origin_s: file.time_origin_s,
        duration_s: file.duration_s,
        ..Analysis::default()
    };
    a.events = file
        .events
        .iter()
        .map(|e| GaitEvent {
            t_s: e.t_s,
            boundary_s: e.t_s,
            kind: match e.kind {
                EventType::InitialContact => EventKind::InitialContact,
                EventType::FinalContact => EventKind::FinalContact,
            },
            side: e.side,
            bout: e.bout,
            index: 0,
            step_period_s: 0.0,
            decided_at_s: 0.0,
            side_confidence: nan(e.side_confidence),
        })
        .collect();
    a.steps = file
        .steps
        .iter()
        .map(|s| Step {
            index: 0,
            bout: s.bout,
            side: s.side,
            start_s: s.start_s,
            end_s: s.end_s,
            duration_s: s.duration_s,
            length_m: nan(s.length_m),
            excursion_m: nan(s.pelvis_excursion_m),
            heading_change_deg: nan(s.heading_change_deg),
        })
        .collect();
    a.strides = file
        .strides
        .iter()
        .map(|s| Stride {
            index: 0,
            bout: s.bout,
            side: s.side,
            start_s: s.start_s,
            end_s: s.end_s,
            length_m: nan(s.length_m),
            duration_s: s.duration_s,
            speed_mps: nan(s.speed_mps),
            stance_s: s.stance_s,
            swing_s: s.swing_s,
            double_support_s: s.double_support_s,
        })
        .collect();
    let stat = |s: &gait_model::formats::analysis::StatRecord| Stat {
        mean: nan(s.mean),
        sd: nan(s.sd),
        count: s.n,
    };
    a.bouts = file
        .bouts
        .iter()
        .map(|b| Bout {
            index: b.index,
            start_s: b.start_s,
            end_s: b.end_s,
            n_steps: b.n_steps,
            n_strides: b.n_strides,
            cadence_steps_per_min: nan(b.cadence_steps_per_min),
            walking_speed_mps: nan(b.walking_speed_mps),
            stride_length_m: Stat {
                mean: nan(b.stride_length_m),
                sd: nan(b.stride_length_sd_m),
                count: b.n_strides,
            },
            step_length_m: stat(&b.step_length_m),
            step_time_s: stat(&b.step_time_s),
            stride_time_s: stat(&b.stride_time_s),
            stance_s: stat(&b.stance_s),
            swing_s: stat(&b.swing_s),
            stance_percent: stat(&b.stance_percent),
            double_support_s: stat(&b.double_support_s),
            step_time_cv_percent: nan(b.step_time_cv_percent),
            step_time_asymmetry_percent: nan(b.step_time_asymmetry_percent),
            step_length_asymmetry_percent: nan(b.step_length_asymmetry_percent),
            pelvis: Vec::new(),
        })
        .collect();
    a
}

#[derive(Debug, Clone, serde::Deserialize)]
pub(super) struct Contact {
    pub(super) t_s: Option<f64>,
    pub(super) side: String,
}

#[derive(Debug, Clone, serde::Deserialize)]
pub(super) struct RefStride {
    pub(super) start_s: Option<f64>,
    pub(super) end_s: Option<f64>,
    pub(super) length_m: Option<f64>,
    pub(super) duration_s: Option<f64>,
    pub(super) speed_mps: Option<f64>,
    pub(super) stance_s: Option<f64>,
    pub(super) swing_s: Option<f64>,
}

#[derive(Debug, Clone, serde::Deserialize)]
pub(super) struct RefBout {
    pub(super) start_s: f64,
    pub(super) end_s: f64,
    pub(super) cadence_steps_per_min: Option<f64>,
    pub(super) walking_speed_mps: Option<f64>,
    pub(super) avg_stride_length_m: Option<f64>,
    #[serde(default)]
    pub(super) initial_contacts: Vec<Contact>,
    #[serde(default)]
    pub(super) final_contacts: Vec<Contact>,
    #[serde(default)]
    pub(super) strides: Vec<RefStride>,
}

pub(super) fn parse_side(s: &str) -> Side {
    match s {
        "left" => Side::Left,
        "right" => Side::Right,
        _ => Side::Unknown,
    }
}
