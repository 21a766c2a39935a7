//! `gait analyze-eval`: `gait analyze`'s pipeline on recordings with a gait reference (the
//! mobgap-lab format: `*.imu.csv` + `*.reference.json` with INDIP and Stereophoto walking bouts),
//! scored per trial and overall.
//!
//! Matching: a detected contact and a reference contact match when they are within ±0.25 s
//! (Mobilise-D's 0.5 s window centred on the reference), one to one, closest pairs first; only
//! detections within the span a reference bout annotates (its first to last contact of that
//! kind, ±0.5 s) count, since the references annotate walking bouts only. A stride matches when
//! its start and end contacts both match. A bout matches the reference bout it overlaps most;
//! the Mobilise-D figures also count only bouts whose overlap is at least 80 % of both
//! (`WB_OVERLAP`), as its published full-pipeline results do.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use gait_events::{EventKind, Side};
use gait_model::AxisMap;
use gait_model::formats::AnalysisFile;
use gait_parameters::estimator::steady;

use crate::analyze::{AnalyzeArgs, analyze_file, config};
use crate::pipeline::Analysis;

pub const TOLERANCE_S: f64 = 0.25;
/// Mobilise-D's walking-bout matching (mobgap `categorize_intervals`, Kirk et al. 2024): a
/// detected bout matches a reference bout when their overlap is ≥ 80 % of each.
pub const WB_OVERLAP: f64 = 0.8;
/// A trial's contacts of one foot whose median lag between the two references is at least this
/// are listed (a third of the contacts' tolerance: more than the references' usual spread).
const SIDE_LAG_S: f64 = 0.05;

#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Folder with *.imu.csv and *.reference.json (e.g. ../shared/data/mobgap-lab)
    #[arg(default_value = "../shared/data/mobgap-lab")]
    pub dir: PathBuf,
    /// Sensor axes of the recordings [default: the mobgap convention]
    #[arg(long, default_value = "x=up,y=right,z=forward")]
    pub axes: AxisMap,
    /// Ignore --axes: the vertical from gravity and forward from the walking, as for a sensor
    /// mounted in an unknown orientation
    #[arg(long, conflicts_with = "axes")]
    pub infer_axes: bool,
    /// Step-length multiplier (default: the analysis default)
    #[arg(long)]
    pub step_factor: Option<f64>,
    /// Score analyses already made (gait-analysis/1 JSON files named TRIAL.json, e.g. another
    /// tool's output) instead of running ours
    #[arg(long)]
    pub analyses: Option<PathBuf>,
    /// Write every figure as JSON
    #[arg(long)]
    pub json: Option<PathBuf>,
}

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
struct Contact {
    t_s: Option<f64>,
    side: String,
}

#[derive(Debug, Clone, serde::Deserialize)]
struct RefStride {
    start_s: Option<f64>,
    end_s: Option<f64>,
    length_m: Option<f64>,
    duration_s: Option<f64>,
    speed_mps: Option<f64>,
    stance_s: Option<f64>,
    swing_s: Option<f64>,
}

#[derive(Debug, Clone, serde::Deserialize)]
struct RefBout {
    start_s: f64,
    end_s: f64,
    cadence_steps_per_min: Option<f64>,
    walking_speed_mps: Option<f64>,
    avg_stride_length_m: Option<f64>,
    #[serde(default)]
    initial_contacts: Vec<Contact>,
    #[serde(default)]
    final_contacts: Vec<Contact>,
    #[serde(default)]
    strides: Vec<RefStride>,
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Detection {
    pub tp: usize,
    pub fp: usize,
    pub fn_: usize,
    pub abs_error_s: Vec<f64>,
    pub error_s: Vec<f64>,
    pub side_correct: usize,
    pub side_checked: usize,
}

impl Detection {
    pub fn precision(&self) -> f64 {
        self.tp as f64 / (self.tp + self.fp) as f64
    }
    pub fn recall(&self) -> f64 {
        self.tp as f64 / (self.tp + self.fn_) as f64
    }
    pub fn f1(&self) -> f64 {
        2.0 * self.tp as f64 / (2 * self.tp + self.fp + self.fn_) as f64
    }
    pub fn timing_ms(&self) -> f64 {
        1000.0 * mean(&self.abs_error_s)
    }
    pub fn lr_accuracy(&self) -> f64 {
        self.side_correct as f64 / self.side_checked as f64
    }
    fn add(&mut self, o: &Detection) {
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
        self.abs_error_s.extend(&o.abs_error_s);
        self.error_s.extend(&o.error_s);
        self.side_correct += o.side_correct;
        self.side_checked += o.side_checked;
    }
}

/// Errors (ours − reference) of one quantity over matched pairs.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Errors {
    pub errors: Vec<f64>,
    pub reference: Vec<f64>,
}

impl Errors {
    fn push(&mut self, ours: f64, reference: Option<f64>) {
        if let Some(r) = reference
            && ours.is_finite()
            && r.is_finite()
        {
            self.errors.push(ours - r);
            self.reference.push(r);
        }
    }
    pub fn mae(&self) -> f64 {
        mean(&self.errors.iter().map(|e| e.abs()).collect::<Vec<_>>())
    }
    pub fn bias(&self) -> f64 {
        mean(&self.errors)
    }
    fn add(&mut self, o: &Errors) {
        self.errors.extend(&o.errors);
        self.reference.extend(&o.reference);
    }
}

/// The median of `x` (NaN when empty).
fn median(x: &[f64]) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        f64::NAN
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Score {
    pub initial_contacts: Detection,
    pub final_contacts: Detection,
    pub stride_length_m: Errors,
    pub stride_duration_s: Errors,
    pub stride_speed_mps: Errors,
    pub stance_s: Errors,
    pub swing_s: Errors,
    pub bout_cadence_spm: Errors,
    pub bout_speed_mps: Errors,
    pub bout_stride_length_m: Errors,
    /// The same over our steps and strides inside each reference bout (Mobilise-D's block level).
    pub in_bout_cadence_spm: Errors,
    pub in_bout_speed_mps: Errors,
    pub in_bout_stride_length_m: Errors,
    /// Bouts matched as Mobilise-D matches them for its published full-pipeline figures: the
    /// overlap is at least `WB_OVERLAP` of both the reference and the detected bout.
    pub wb_cadence_spm: Errors,
    pub wb_speed_mps: Errors,
    pub wb_stride_length_m: Errors,
    /// Mobilise-D's "combined" evaluation: per trial, the median over our bouts against the
    /// median over the reference's (one pair per trial; no bout matching).
    pub trial_cadence_spm: Errors,
    pub trial_speed_mps: Errors,
    pub trial_stride_length_m: Errors,
    /// The reference's own contacts summarised as our bouts are (steps up to `max_step_s`, the
    /// steady state) against the reference's cadence: what of the bout cadence error is a
    /// difference of definition (the reference averages 120 / stride time over its strides).
    pub reference_contacts_cadence_spm: Errors,
    /// Speeds of the reference's strides that have a stride of ours (found) and that have none
    /// (missed), and a matched bout's speed against the reference's mean over only the strides
    /// we found: how much of the bout speed error is the strides we miss.
    pub found_stride_speeds_mps: Vec<f64>,
    pub missed_stride_speeds_mps: Vec<f64>,
    pub bout_speed_found_strides_mps: Errors,
    pub bouts_reference: usize,
    pub bouts_matched: usize,
    pub bouts_matched_wb: usize,
}

impl Score {
    fn add(&mut self, o: &Score) {
        self.initial_contacts.add(&o.initial_contacts);
        self.final_contacts.add(&o.final_contacts);
        for (a, b) in [
            (&mut self.stride_length_m, &o.stride_length_m),
            (&mut self.stride_duration_s, &o.stride_duration_s),
            (&mut self.stride_speed_mps, &o.stride_speed_mps),
            (&mut self.stance_s, &o.stance_s),
            (&mut self.swing_s, &o.swing_s),
            (&mut self.bout_cadence_spm, &o.bout_cadence_spm),
            (&mut self.bout_speed_mps, &o.bout_speed_mps),
            (&mut self.bout_stride_length_m, &o.bout_stride_length_m),
            (&mut self.in_bout_cadence_spm, &o.in_bout_cadence_spm),
            (&mut self.in_bout_speed_mps, &o.in_bout_speed_mps),
            (
                &mut self.in_bout_stride_length_m,
                &o.in_bout_stride_length_m,
            ),
            (&mut self.wb_cadence_spm, &o.wb_cadence_spm),
            (&mut self.wb_speed_mps, &o.wb_speed_mps),
            (&mut self.wb_stride_length_m, &o.wb_stride_length_m),
            (&mut self.trial_cadence_spm, &o.trial_cadence_spm),
            (&mut self.trial_speed_mps, &o.trial_speed_mps),
            (&mut self.trial_stride_length_m, &o.trial_stride_length_m),
            (
                &mut self.reference_contacts_cadence_spm,
                &o.reference_contacts_cadence_spm,
            ),
            (
                &mut self.bout_speed_found_strides_mps,
                &o.bout_speed_found_strides_mps,
            ),
        ] {
            a.add(b);
        }
        self.found_stride_speeds_mps
            .extend(&o.found_stride_speeds_mps);
        self.missed_stride_speeds_mps
            .extend(&o.missed_stride_speeds_mps);
        self.bouts_reference += o.bouts_reference;
        self.bouts_matched += o.bouts_matched;
        self.bouts_matched_wb += o.bouts_matched_wb;
    }
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct TrialScore {
    pub trial: String,
    pub system: String,
    pub score: Score,
    /// On the Stereophoto row of a trial that has both: Stereophoto against INDIP, matched as
    /// ours are (what the two references themselves disagree by).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub references: Option<Agreement>,
}

/// One reference against the other (`Errors::push(stereophoto, indip)`).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Agreement {
    /// Initial contacts of the left and the right foot, matched one to one within the tolerance
    /// (s; Stereophoto − INDIP): a foot-worn reference may see one foot's landing later than
    /// the cameras do (a foot that lands flat).
    pub initial_contact_left_s: Errors,
    pub initial_contact_right_s: Errors,
    pub stride_length_m: Errors,
    pub bout_cadence_spm: Errors,
    pub bout_speed_mps: Errors,
    pub bout_stride_length_m: Errors,
}

impl Agreement {
    fn add(&mut self, o: &Agreement) {
        self.initial_contact_left_s.add(&o.initial_contact_left_s);
        self.initial_contact_right_s.add(&o.initial_contact_right_s);
        self.stride_length_m.add(&o.stride_length_m);
        self.bout_cadence_spm.add(&o.bout_cadence_spm);
        self.bout_speed_mps.add(&o.bout_speed_mps);
        self.bout_stride_length_m.add(&o.bout_stride_length_m);
    }
}

/// The item whose span overlaps [start, end] most, and by how much, if any overlaps it.
fn most_overlapping<T>(
    items: impl IntoIterator<Item = T>,
    span: impl Fn(&T) -> (f64, f64),
    (start, end): (f64, f64),
) -> Option<(T, f64)> {
    items
        .into_iter()
        .map(|o| {
            let (a, b) = span(&o);
            let overlap = (b.min(end) - a.max(start)).max(0.0);
            (o, overlap)
        })
        .filter(|(_, overlap)| *overlap > 0.0)
        .max_by(|x, y| x.1.total_cmp(&y.1))
}

/// The item whose span has both ends within the contacts' tolerance of [start, end], the
/// closest one.
fn nearest_stride<T>(
    items: impl IntoIterator<Item = T>,
    span: impl Fn(&T) -> Option<(f64, f64)>,
    (start, end): (f64, f64),
) -> Option<T> {
    let distance = |o: &T| {
        span(o)
            .filter(|(a, b)| (a - start).abs() <= TOLERANCE_S && (b - end).abs() <= TOLERANCE_S)
            .map(|(a, b)| (a - start).abs() + (b - end).abs())
    };
    items
        .into_iter()
        .filter_map(|o| distance(&o).map(|d| (o, d)))
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .map(|(o, _)| o)
}

/// Stereophoto against INDIP: strides whose ends agree within the contacts' tolerance, and each
/// INDIP bout against the Stereophoto bout that overlaps it most (as our bouts are matched).
fn agreement(indip: &[RefBout], stereo: &[RefBout]) -> Agreement {
    let mut g = Agreement::default();
    let contacts = |bouts: &[RefBout]| -> Vec<(f64, Side)> {
        bouts
            .iter()
            .flat_map(|b| &b.initial_contacts)
            .filter_map(|c| c.t_s.map(|t| (t, parse_side(&c.side))))
            .collect()
    };
    let (ci, cs) = (contacts(indip), contacts(stereo));
    let times = |c: &[(f64, Side)]| c.iter().map(|x| x.0).collect::<Vec<_>>();
    for (i, j) in match_times(&times(&cs), &times(&ci)) {
        let errors = match ci[j].1 {
            Side::Left => &mut g.initial_contact_left_s,
            Side::Right => &mut g.initial_contact_right_s,
            Side::Unknown => continue,
        };
        errors.push(cs[i].0, Some(ci[j].0));
    }
    let ends = |o: &&RefStride| o.start_s.zip(o.end_s);
    for r in indip.iter().flat_map(|b| &b.strides) {
        let Some(span) = ends(&r) else { continue };
        if let Some(o) = nearest_stride(stereo.iter().flat_map(|b| &b.strides), ends, span) {
            g.stride_length_m
                .push(o.length_m.unwrap_or(f64::NAN), r.length_m);
        }
    }
    for r in indip {
        let Some((o, _)) = most_overlapping(stereo, |o| (o.start_s, o.end_s), (r.start_s, r.end_s))
        else {
            continue;
        };
        let value = |v: Option<f64>| v.unwrap_or(f64::NAN);
        g.bout_cadence_spm
            .push(value(o.cadence_steps_per_min), r.cadence_steps_per_min);
        g.bout_speed_mps
            .push(value(o.walking_speed_mps), r.walking_speed_mps);
        g.bout_stride_length_m
            .push(value(o.avg_stride_length_m), r.avg_stride_length_m);
    }
    g
}

fn parse_side(s: &str) -> Side {
    match s {
        "left" => Side::Left,
        "right" => Side::Right,
        _ => Side::Unknown,
    }
}

/// One-to-one matching of detected to reference times within the tolerance, closest first.
fn match_times(ours: &[f64], reference: &[f64]) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, a) in ours.iter().enumerate() {
        for (j, b) in reference.iter().enumerate() {
            let d = (a - b).abs();
            if d <= TOLERANCE_S {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (mut used_a, mut used_b) = (vec![false; ours.len()], vec![false; reference.len()]);
    let mut out = Vec::new();
    for (_, i, j) in pairs {
        if !used_a[i] && !used_b[j] {
            used_a[i] = true;
            used_b[j] = true;
            out.push((i, j));
        }
    }
    out
}

fn score_contacts(
    a: &Analysis,
    kind: EventKind,
    bouts: &[RefBout],
    reference: &[Contact],
) -> Detection {
    let reported: std::collections::BTreeSet<u64> = a.bouts.iter().map(|b| b.index).collect();
    // Each bout's span of annotated contacts of this kind: a reference bout runs from its first
    // initial contact to its last, but its first final contact is the one after its second
    // initial contact (the other foot's toe-off before it belongs to no stride of the bout and is
    // never annotated), so a real toe-off there would count as a false one.
    let spans: Vec<(f64, f64)> = bouts
        .iter()
        .filter_map(|b| {
            let annotated = match kind {
                EventKind::InitialContact => &b.initial_contacts,
                EventKind::FinalContact => &b.final_contacts,
            };
            let times = annotated.iter().filter_map(|c| c.t_s);
            let first = times.clone().min_by(f64::total_cmp)?;
            Some((first, times.max_by(f64::total_cmp)?))
        })
        .collect();
    let ours: Vec<(f64, Side)> = a
        .events
        .iter()
        .filter(|e| e.kind == kind && reported.contains(&e.bout))
        .filter(|e| {
            spans
                .iter()
                .any(|&(first, last)| e.t_s >= first - 0.5 && e.t_s <= last + 0.5)
        })
        .map(|e| (e.t_s, e.side))
        .collect();
    let times: Vec<f64> = ours.iter().map(|o| o.0).collect();
    let reference: Vec<&Contact> = reference.iter().filter(|c| c.t_s.is_some()).collect();
    let ref_times: Vec<f64> = reference.iter().filter_map(|c| c.t_s).collect();
    let pairs = match_times(&times, &ref_times);
    let mut d = Detection {
        tp: pairs.len(),
        fp: ours.len() - pairs.len(),
        fn_: reference.len() - pairs.len(),
        ..Default::default()
    };
    for (i, j) in pairs {
        let e = times[i] - ref_times[j];
        d.error_s.push(e);
        d.abs_error_s.push(e.abs());
        let (o, r) = (ours[i].1, parse_side(&reference[j].side));
        if o != Side::Unknown && r != Side::Unknown {
            d.side_checked += 1;
            if o == r {
                d.side_correct += 1;
            }
        }
    }
    d
}

fn score(a: &Analysis, bouts: &[RefBout], max_step_s: f64) -> Score {
    let ics: Vec<Contact> = bouts
        .iter()
        .flat_map(|b| b.initial_contacts.clone())
        .collect();
    let fcs: Vec<Contact> = bouts
        .iter()
        .flat_map(|b| b.final_contacts.clone())
        .collect();
    let mut s = Score {
        initial_contacts: score_contacts(a, EventKind::InitialContact, bouts, &ics),
        final_contacts: score_contacts(a, EventKind::FinalContact, bouts, &fcs),
        bouts_reference: bouts.len(),
        ..Default::default()
    };
    let reported: std::collections::BTreeSet<u64> = a.bouts.iter().map(|b| b.index).collect();
    let strides: Vec<_> = a
        .strides
        .iter()
        .filter(|x| reported.contains(&x.bout))
        .collect();
    let ours_near =
        |span: (f64, f64)| nearest_stride(strides.iter(), |o| Some((o.start_s, o.end_s)), span);
    for r in bouts {
        // Each reference stride against ours, and its speed as found (a stride of ours matches)
        // or missed.
        let mut found = Vec::new();
        for x in &r.strides {
            let Some(span) = x.start_s.zip(x.end_s) else {
                continue;
            };
            let ours = ours_near(span);
            if let Some(o) = ours {
                s.stride_length_m.push(o.length_m, x.length_m);
                s.stride_duration_s.push(o.duration_s, x.duration_s);
                s.stride_speed_mps.push(o.speed_mps, x.speed_mps);
                s.stance_s.push(o.stance_s.unwrap_or(f64::NAN), x.stance_s);
                s.swing_s.push(o.swing_s.unwrap_or(f64::NAN), x.swing_s);
            }
            let Some(v) = x.speed_mps.filter(|v| v.is_finite()) else {
                continue;
            };
            if ours.is_some() {
                found.push(v);
            } else {
                s.missed_stride_speeds_mps.push(v);
            }
        }
        s.found_stride_speeds_mps.extend(&found);
        let contacts: Vec<f64> = r.initial_contacts.iter().filter_map(|c| c.t_s).collect();
        let steps: Vec<f64> = contacts
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d <= max_step_s)
            .collect();
        let steps = steady(&steps);
        if !steps.is_empty() {
            s.reference_contacts_cadence_spm
                .push(60.0 / mean(steps), r.cadence_steps_per_min);
        }
        let inside =
            |start: f64, end: f64| start >= r.start_s - TOLERANCE_S && end <= r.end_s + TOLERANCE_S;
        let steps: Vec<f64> = a
            .steps
            .iter()
            .filter(|x| reported.contains(&x.bout) && inside(x.start_s, x.end_s))
            .map(|x| x.duration_s)
            .collect();
        let inner: Vec<_> = strides
            .iter()
            .filter(|x| inside(x.start_s, x.end_s))
            .collect();
        if !steps.is_empty() {
            s.in_bout_cadence_spm
                .push(60.0 / mean(&steps), r.cadence_steps_per_min);
        }
        if !inner.is_empty() {
            let length = mean(&inner.iter().map(|x| x.length_m).collect::<Vec<_>>());
            let duration = mean(&inner.iter().map(|x| x.duration_s).collect::<Vec<_>>());
            s.in_bout_stride_length_m
                .push(length, r.avg_stride_length_m);
            s.in_bout_speed_mps
                .push(length / duration, r.walking_speed_mps);
        }
        let best = most_overlapping(&a.bouts, |o| (o.start_s, o.end_s), (r.start_s, r.end_s));
        if let Some((o, overlap)) = best {
            // The same three errors of a matched bout, for either matching rule.
            let push = |[cadence, speed, length]: [&mut Errors; 3]| {
                cadence.push(o.cadence_steps_per_min, r.cadence_steps_per_min);
                speed.push(o.walking_speed_mps, r.walking_speed_mps);
                length.push(o.stride_length_m.mean, r.avg_stride_length_m);
            };
            if overlap >= WB_OVERLAP * (r.end_s - r.start_s)
                && overlap >= WB_OVERLAP * (o.end_s - o.start_s)
            {
                s.bouts_matched_wb += 1;
                push([
                    &mut s.wb_cadence_spm,
                    &mut s.wb_speed_mps,
                    &mut s.wb_stride_length_m,
                ]);
            }
            if !found.is_empty() {
                s.bout_speed_found_strides_mps
                    .push(o.walking_speed_mps, Some(mean(&found)));
            }
            s.bouts_matched += 1;
            push([
                &mut s.bout_cadence_spm,
                &mut s.bout_speed_mps,
                &mut s.bout_stride_length_m,
            ]);
        }
    }
    // The trial's medians over the finite values of each side; no pair when a side has none.
    let median_of = |v: Vec<f64>| {
        let v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
        (!v.is_empty()).then(|| median(&v))
    };
    let missing = |v: Option<f64>| v.unwrap_or(f64::NAN);
    for (ours, reference, errors) in [
        (
            a.bouts.iter().map(|o| o.cadence_steps_per_min).collect(),
            bouts
                .iter()
                .map(|r| missing(r.cadence_steps_per_min))
                .collect(),
            &mut s.trial_cadence_spm,
        ),
        (
            a.bouts.iter().map(|o| o.walking_speed_mps).collect(),
            bouts.iter().map(|r| missing(r.walking_speed_mps)).collect(),
            &mut s.trial_speed_mps,
        ),
        (
            a.bouts.iter().map(|o| o.stride_length_m.mean).collect(),
            bouts
                .iter()
                .map(|r| missing(r.avg_stride_length_m))
                .collect(),
            &mut s.trial_stride_length_m,
        ),
    ] {
        if let Some(o) = median_of(ours) {
            errors.push(o, median_of(reference));
        }
    }
    s
}

pub fn evaluate(args: &EvalArgs) -> anyhow::Result<Vec<TrialScore>> {
    let mut trials: Vec<PathBuf> = std::fs::read_dir(&args.dir)
        .with_context(|| format!("cannot read {}", args.dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".reference.json"))
        .collect();
    trials.sort();
    if trials.is_empty() {
        bail!("{}: no *.reference.json files", args.dir.display());
    }
    if let Some(output) = &args.json {
        // Every file it reads lies in the two folders.
        for dir in std::iter::once(&args.dir).chain(&args.analyses) {
            let read: Vec<PathBuf> = std::fs::read_dir(dir)
                .with_context(|| format!("cannot read {}", dir.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .collect();
            let read: Vec<&Path> = read.iter().map(PathBuf::as_path).collect();
            gait_io::refuse_overwriting_inputs(output, &read)?;
        }
    }
    let results = crate::orientation::per_file_in_parallel(&trials, |t| evaluate_trial(t, args))?;
    let results: Vec<TrialScore> = results.into_iter().flatten().collect();
    if let Some(path) = &args.json {
        gait_io::write_atomically(path, &serde_json::to_vec_pretty(&results)?)?;
    }
    Ok(results)
}

fn evaluate_trial(reference: &Path, args: &EvalArgs) -> anyhow::Result<Vec<TrialScore>> {
    let name = reference
        .file_name()
        .map(|n| {
            n.to_string_lossy()
                .trim_end_matches(".reference.json")
                .to_owned()
        })
        .unwrap_or_default();
    let imu = reference.with_file_name(format!("{name}.imu.csv"));
    let text = std::fs::read_to_string(reference)
        .with_context(|| format!("cannot read {}", reference.display()))?;
    // Written by Python's json: NaN for missing values, which strict JSON has no word for.
    let text = text.replace(": NaN", ": null");
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not JSON", reference.display()))?;
    // The pendulum's leg length: the sensor's height, else from the body height (as `--height`).
    let participant = &json["participant"];
    let (leg_length, height) = match (
        participant["sensor_height_m"].as_f64(),
        participant["height_m"].as_f64(),
    ) {
        (Some(leg), _) => (Some(leg), None),
        (None, Some(height)) => (None, Some(height)),
        (None, None) => bail!(
            "{}: the participant has neither sensor_height_m nor height_m (the leg length of the step-length model)",
            reference.display()
        ),
    };
    let axes = (!args.infer_axes).then_some(args.axes);
    let mut analyze = AnalyzeArgs {
        input: imu.clone(),
        axes,
        leg_length,
        height,
        step_factor: gait_parameters::EstimatorParams::default().step_length_factor,
        json: None,
        csv: None,
        filter: default_filter(),
    };
    if let Some(k) = args.step_factor {
        analyze.step_factor = k;
    }
    let config = config(&analyze)?;
    let analysis = match &args.analyses {
        Some(dir) => {
            let path = dir.join(format!("{name}.json"));
            let bytes =
                std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
            let file = AnalysisFile::from_slice(&bytes)
                .with_context(|| format!("{} is not a gait-analysis/1 file", path.display()))?;
            analysis_from_file(&file)
        }
        None => analyze_file(&imu, axes.as_ref(), None, &config)?,
    }
    // The references are stamped on the CSV's own t_s.
    .on_input_clock();
    let mut out = Vec::new();
    let mut by_system = Vec::new();
    for system in ["INDIP", "Stereophoto"] {
        let bouts: Vec<RefBout> = match json["systems"]
            .get(system)
            .and_then(|s| s.get("walking_bouts"))
        {
            Some(v) => serde_json::from_value(v.clone())
                .with_context(|| format!("{}: {system} walking bouts", reference.display()))?,
            None => continue,
        };
        if bouts.is_empty() {
            continue;
        }
        out.push(TrialScore {
            trial: name.clone(),
            system: system.into(),
            score: score(&analysis, &bouts, config.parameters.max_step_s),
            references: None,
        });
        by_system.push(bouts);
    }
    if let ([indip, stereo], [_, stereo_row]) = (&by_system[..], &mut out[..]) {
        stereo_row.references = Some(agreement(indip, stereo));
    }
    Ok(out)
}

fn default_filter() -> crate::orientation::FilterArgs {
    use clap::Parser;
    #[derive(clap::Parser)]
    struct Defaults {
        #[command(flatten)]
        filter: crate::orientation::FilterArgs,
    }
    Defaults::parse_from(["defaults"]).filter
}

pub fn format_table(results: &[TrialScore]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<22} {:<11} {:>5} {:>5} {:>5} {:>6} {:>5} {:>6} {:>5} | {:>7} {:>7} {:>7} {:>7} {:>7} | {:>6} {:>6} {:>6}",
        "trial",
        "reference",
        "IC P",
        "IC R",
        "IC F1",
        "IC ms",
        "FC F1",
        "FC ms",
        "L/R",
        "SL m",
        "dur s",
        "v m/s",
        "stance",
        "swing",
        "cad",
        "WS",
        "SLbout"
    );
    let f = |v: f64, p: usize| {
        if v.is_finite() {
            format!("{v:.p$}")
        } else {
            "-".into()
        }
    };
    let row = |s: &mut String, trial: &str, system: &str, sc: &Score| {
        let (i, fc) = (&sc.initial_contacts, &sc.final_contacts);
        let _ = writeln!(
            s,
            "{:<22} {:<11} {:>5} {:>5} {:>5} {:>6} {:>5} {:>6} {:>5} | {:>7} {:>7} {:>7} {:>7} {:>7} | {:>6} {:>6} {:>6}",
            trial,
            system,
            f(i.precision(), 2),
            f(i.recall(), 2),
            f(i.f1(), 2),
            f(i.timing_ms(), 0),
            f(fc.f1(), 2),
            f(fc.timing_ms(), 0),
            f(i.lr_accuracy(), 2),
            f(sc.stride_length_m.mae(), 3),
            f(sc.stride_duration_s.mae(), 3),
            f(sc.stride_speed_mps.mae(), 3),
            f(sc.stance_s.mae(), 3),
            f(sc.swing_s.mae(), 3),
            f(sc.bout_cadence_spm.mae(), 1),
            f(sc.bout_speed_mps.mae(), 3),
            f(sc.bout_stride_length_m.mae(), 3)
        );
    };
    for r in results {
        row(&mut s, &r.trial, &r.system, &r.score);
    }
    // A bout-level comparison's three figures, as every bout-level line prints them.
    let bout_figures = |cadence: &Errors, speed: &Errors, length: &Errors| {
        format!(
            "cadence MAE {} steps/min (bias {}), walking speed MAE {} m/s (bias {}), stride length MAE {} m (bias {})",
            f(cadence.mae(), 1),
            f(cadence.bias(), 1),
            f(speed.mae(), 3),
            f(speed.bias(), 3),
            f(length.mae(), 3),
            f(length.bias(), 3)
        )
    };
    let tests: Vec<String> = {
        let mut t: Vec<String> = results
            .iter()
            .filter_map(|r| r.trial.split('_').nth(1).map(str::to_owned))
            .collect();
        t.sort();
        t.dedup();
        t
    };
    for system in ["INDIP", "Stereophoto"] {
        for test in &tests {
            let mut group = Score::default();
            for r in results
                .iter()
                .filter(|r| r.system == system && r.trial.split('_').nth(1) == Some(test))
            {
                group.add(&r.score);
            }
            row(&mut s, &format!("{test} (pooled)"), system, &group);
        }
        let mut all = Score::default();
        for r in results.iter().filter(|r| r.system == system) {
            all.add(&r.score);
        }
        row(&mut s, "ALL (pooled)", system, &all);
        let _ = writeln!(
            s,
            "  {system}: inside the reference bouts (block level): {}",
            bout_figures(
                &all.in_bout_cadence_spm,
                &all.in_bout_speed_mps,
                &all.in_bout_stride_length_m
            )
        );
        let _ = writeln!(
            s,
            "  {system}: reference strides without a stride of ours: {} of {}, mean speed {} m/s (those we found: {} m/s); our bout speed against the reference's mean over only the strides we found: MAE {} m/s (bias {}): the rest of the bout speed error is the strides we miss",
            all.missed_stride_speeds_mps.len(),
            all.missed_stride_speeds_mps.len() + all.found_stride_speeds_mps.len(),
            f(mean(&all.missed_stride_speeds_mps), 2),
            f(mean(&all.found_stride_speeds_mps), 2),
            f(all.bout_speed_found_strides_mps.mae(), 3),
            f(all.bout_speed_found_strides_mps.bias(), 3)
        );
        let _ = writeln!(
            s,
            "  {system}: bouts matched as Mobilise-D's published figures match them (overlap ≥ {:.0} % of both bouts): {}/{}; {}",
            100.0 * WB_OVERLAP,
            all.bouts_matched_wb,
            all.bouts_reference,
            bout_figures(
                &all.wb_cadence_spm,
                &all.wb_speed_mps,
                &all.wb_stride_length_m
            )
        );
        let _ = writeln!(
            s,
            "  {system}: per trial (Mobilise-D's combined evaluation: the median over a trial's bouts, ours against the reference's; {} trials): {}",
            all.trial_cadence_spm.errors.len(),
            bout_figures(
                &all.trial_cadence_spm,
                &all.trial_speed_mps,
                &all.trial_stride_length_m
            )
        );
        let _ = writeln!(
            s,
            "  {system}: the reference's own contacts summarised as our bouts are (steps up to the estimator's longest step, first and last left out): cadence MAE {} steps/min (bias {}) against its cadence (the mean over its strides of 120 / stride time): with no detection error at all, the two definitions of a bout's cadence differ by this much",
            f(all.reference_contacts_cadence_spm.mae(), 1),
            f(all.reference_contacts_cadence_spm.bias(), 1)
        );
        let _ = writeln!(
            s,
            "  {system}: bias (ours − reference): stride length {} m, stride duration {} s, speed {} m/s, stance {} s, swing {} s; bout cadence {} steps/min, speed {} m/s; IC timing bias {} ms; bouts matched {}/{}",
            f(all.stride_length_m.bias(), 3),
            f(all.stride_duration_s.bias(), 3),
            f(all.stride_speed_mps.bias(), 3),
            f(all.stance_s.bias(), 3),
            f(all.swing_s.bias(), 3),
            f(all.bout_cadence_spm.bias(), 1),
            f(all.bout_speed_mps.bias(), 3),
            f(1000.0 * mean(&all.initial_contacts.error_s), 0),
            all.bouts_matched,
            all.bouts_reference
        );
    }
    // The two references against each other, matched as ours are: how far apart two gold
    // standards already are.
    let mut groups: Vec<(String, Agreement)> = tests
        .iter()
        .map(|t| (t.clone(), Agreement::default()))
        .collect();
    groups.push(("all".into(), Agreement::default()));
    for r in results {
        let Some(g) = &r.references else { continue };
        for (test, total) in groups.iter_mut() {
            if test == "all" || r.trial.split('_').nth(1) == Some(test.as_str()) {
                total.add(g);
            }
        }
    }
    for (test, g) in groups
        .iter()
        .filter(|(_, g)| !g.bout_cadence_spm.errors.is_empty())
    {
        let _ = writeln!(
            s,
            "  Stereophoto against INDIP ({test}): stride length MAE {} m ({} strides); per bout cadence {} steps/min, walking speed {} m/s, stride length {} m ({} bouts)",
            f(g.stride_length_m.mae(), 3),
            g.stride_length_m.errors.len(),
            f(g.bout_cadence_spm.mae(), 1),
            f(g.bout_speed_mps.mae(), 3),
            f(g.bout_stride_length_m.mae(), 3),
            g.bout_cadence_spm.errors.len()
        );
        let lag = |e: &Errors| -1000.0 * median(&e.errors);
        let signed = |v: f64| {
            if v.is_finite() {
                format!("{v:+.0}")
            } else {
                "-".into()
            }
        };
        let mut both_feet = g.initial_contact_left_s.clone();
        both_feet.add(&g.initial_contact_right_s);
        let _ = writeln!(
            s,
            "  Stereophoto against INDIP ({test}): initial contacts timing MAE {} ms ({} contacts), median INDIP − Stereophoto {} ms (left), {} ms (right)",
            f(1000.0 * both_feet.mae(), 0),
            both_feet.errors.len(),
            signed(lag(&g.initial_contact_left_s)),
            signed(lag(&g.initial_contact_right_s))
        );
    }
    // One foot whose contacts the two references put apart: the timing error against either
    // reference there is theirs as much as ours.
    for r in results {
        let Some(g) = &r.references else { continue };
        for (side, e) in [
            ("left", &g.initial_contact_left_s),
            ("right", &g.initial_contact_right_s),
        ] {
            let lag = -median(&e.errors);
            if e.errors.len() >= 3 && lag.abs() >= SIDE_LAG_S {
                let _ = writeln!(
                    s,
                    "  {}: INDIP's {side} contacts {} ms {} Stereophoto's (median of {})",
                    r.trial,
                    f(1000.0 * lag.abs(), 0),
                    if lag > 0.0 { "after" } else { "before" },
                    e.errors.len()
                );
            }
        }
    }
    let _ = writeln!(
        s,
        "MAE columns: SL/dur/v/stance/swing per matched stride; cad/WS/SLbout per matched bout. Contacts matched within ±{TOLERANCE_S} s."
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mobilise-D's combined evaluation pairs the trial's medians, one pair per quantity, and
    /// none where the reference has no value (INDIP without a speed, say).
    #[test]
    fn the_combined_evaluation_pairs_the_trials_medians() {
        let bout = |index: u64, start_s: f64, cadence: f64, speed: Option<f64>, stride: f64| {
            gait_model::Bout {
                index,
                start_s,
                end_s: start_s + 5.0,
                cadence_steps_per_min: cadence,
                walking_speed_mps: speed.unwrap_or(f64::NAN),
                stride_length_m: gait_model::Stat {
                    mean: stride,
                    sd: f64::NAN,
                    count: 0,
                },
                n_steps: 0,
                n_strides: 0,
                step_length_m: Default::default(),
                step_time_s: Default::default(),
                stride_time_s: Default::default(),
                stance_s: Default::default(),
                swing_s: Default::default(),
                stance_percent: Default::default(),
                double_support_s: Default::default(),
                step_time_cv_percent: f64::NAN,
                step_time_asymmetry_percent: f64::NAN,
                step_length_asymmetry_percent: f64::NAN,
                pelvis: Vec::new(),
            }
        };
        let ours = Analysis {
            bouts: vec![
                bout(0, 0.0, 90.0, Some(1.0), 1.0),
                bout(1, 10.0, 130.0, Some(0.8), 1.2),
                bout(2, 20.0, 100.0, None, 1.1),
            ],
            ..Analysis::default()
        };
        let reference: Vec<RefBout> = serde_json::from_value(serde_json::json!([
            {"start_s": 0.0, "end_s": 5.0, "cadence_steps_per_min": 96.0,
             "walking_speed_mps": null, "avg_stride_length_m": 1.0},
            {"start_s": 10.0, "end_s": 15.0, "cadence_steps_per_min": 102.0,
             "walking_speed_mps": null, "avg_stride_length_m": 1.3}
        ]))
        .unwrap();
        let s = score(&ours, &reference, 1.5);
        // Medians: ours 100 steps/min, the reference's (96 + 102) / 2 = 99.
        assert_eq!(s.trial_cadence_spm.errors, vec![1.0]);
        assert_eq!(s.trial_cadence_spm.reference, vec![99.0]);
        assert!(s.trial_speed_mps.errors.is_empty());
        let e = s.trial_stride_length_m.errors[0];
        assert!((e - (1.1 - 1.15)).abs() < 1e-12, "{e}");
    }
}
