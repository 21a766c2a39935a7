//! The scores of a trial: contacts (precision, recall, F1, timing, sides), strides and bouts
//! (errors against the reference), as Mobilise-D reports them.
use gait_events::{EventKind, Side};
use gait_parameters::estimator::steady;

use super::matching::{match_times, most_overlapping, nearest_stride};
use super::reference::{Contact, RefBout, parse_side};
use super::{TOLERANCE_S, WB_OVERLAP};
use crate::pipeline::Analysis;

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Detection {
    pub tp: usize,
    pub fp: usize,
    pub fn_: usize,
    pub abs_error_s: Vec<f64>,
    pub error_s: Vec<f64>,
    pub side_correct: usize,
    pub side_checked: usize,
    /// Each checked contact's side confidence and whether its side was the reference's.
    pub side_confidence: Vec<(f64, bool)>,
    /// Initial contacts of ours 0.5–3 s before the trial's first reference contact, outside
    /// the scored span: in a walk from standing, weight shifts taken for steps (0 for final
    /// contacts).
    pub before_walk: usize,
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
    pub(super) fn add(&mut self, o: &Detection) {
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
        self.abs_error_s.extend(&o.abs_error_s);
        self.error_s.extend(&o.error_s);
        self.side_correct += o.side_correct;
        self.side_checked += o.side_checked;
        self.side_confidence.extend(&o.side_confidence);
        self.before_walk += o.before_walk;
    }

    /// How often a side was right at each level of its confidence: (from, to, contacts, right).
    pub fn side_calibration(&self) -> Vec<(f64, f64, usize, usize)> {
        [
            (0.0, 0.7),
            (0.7, 0.8),
            (0.8, 0.9),
            (0.9, 0.95),
            (0.95, 1.01),
        ]
        .into_iter()
        .map(|(from, to)| {
            let level = self
                .side_confidence
                .iter()
                .filter(|(c, _)| *c >= from && *c < to);
            let right = level.clone().filter(|(_, ok)| *ok).count();
            (from, to, level.count(), right)
        })
        .collect()
    }
}

/// Errors (ours − reference) of one quantity over matched pairs.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Errors {
    pub errors: Vec<f64>,
    pub reference: Vec<f64>,
}

impl Errors {
    pub(super) fn push(&mut self, ours: f64, reference: Option<f64>) {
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
    pub(super) fn add(&mut self, o: &Errors) {
        self.errors.extend(&o.errors);
        self.reference.extend(&o.reference);
    }
}

/// The median of `x` (NaN when empty).
pub(super) fn median(x: &[f64]) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

pub(super) fn mean(x: &[f64]) -> f64 {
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
    pub(super) fn add(&mut self, o: &Score) {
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
    /// (ours, known) m: the reported bouts' steps against a walk of known length.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub known_distance: Option<(f64, f64)>,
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
    pub(super) fn add(&mut self, o: &Agreement) {
        self.initial_contact_left_s.add(&o.initial_contact_left_s);
        self.initial_contact_right_s.add(&o.initial_contact_right_s);
        self.stride_length_m.add(&o.stride_length_m);
        self.bout_cadence_spm.add(&o.bout_cadence_spm);
        self.bout_speed_mps.add(&o.bout_speed_mps);
        self.bout_stride_length_m.add(&o.bout_stride_length_m);
    }
}

pub(super) fn score_contacts(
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
    let reported_events = a
        .events
        .iter()
        .filter(|e| e.kind == kind && reported.contains(&e.bout));
    // Initial contacts only: a bout's first annotated final contact comes after its second
    // initial contact, so real toe-offs lie before that span.
    let walk_start = spans
        .iter()
        .map(|s| s.0)
        .min_by(f64::total_cmp)
        .filter(|_| kind == EventKind::InitialContact);
    let before_walk = walk_start.map_or(0, |first| {
        reported_events
            .clone()
            .filter(|e| e.t_s >= first - 3.0 && e.t_s < first - 0.5)
            .count()
    });
    let ours: Vec<(f64, Side, f64)> = reported_events
        .filter(|e| {
            spans
                .iter()
                .any(|&(first, last)| e.t_s >= first - 0.5 && e.t_s <= last + 0.5)
        })
        .map(|e| (e.t_s, e.side, e.side_confidence))
        .collect();
    let times: Vec<f64> = ours.iter().map(|o| o.0).collect();
    let reference: Vec<&Contact> = reference.iter().filter(|c| c.t_s.is_some()).collect();
    let ref_times: Vec<f64> = reference.iter().filter_map(|c| c.t_s).collect();
    let pairs = match_times(&times, &ref_times);
    let mut d = Detection {
        tp: pairs.len(),
        fp: ours.len() - pairs.len(),
        fn_: reference.len() - pairs.len(),
        before_walk,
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
            d.side_confidence.push((ours[i].2, o == r));
        }
    }
    d
}

pub(super) fn score(a: &Analysis, bouts: &[RefBout], max_step_s: f64) -> Score {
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
#[cfg(test)]
mod tests {
    use super::*;

    /// A bout of ours with the given figures (the rest empty).
    fn bout(
        index: u64,
        start_s: f64,
        cadence: f64,
        speed: Option<f64>,
        stride: f64,
    ) -> gait_model::Bout {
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
    }

    /// Mobilise-D's combined evaluation pairs the trial's medians, one pair per quantity, and
    /// none where the reference has no value (INDIP without a speed, say).
    #[test]
    fn the_combined_evaluation_pairs_the_trials_medians() {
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

    /// Contacts of ours 0.5–3 s before the first reference contact are counted apart (not as
    /// extras of the scored span); those within 0.5 s of the span are scored as usual.
    #[test]
    fn contacts_before_the_walk_are_counted_apart() {
        let contact = |t_s: f64| gait_model::GaitEvent {
            t_s,
            boundary_s: t_s,
            kind: EventKind::InitialContact,
            side: Side::Unknown,
            bout: 0,
            index: 0,
            step_period_s: 0.6,
            decided_at_s: t_s,
            side_confidence: 0.0,
        };
        let ours = Analysis {
            events: [1.0, 4.2, 5.1, 5.7, 6.0, 6.6, 7.2].map(contact).to_vec(),
            bouts: vec![bout(0, 0.0, 100.0, None, 1.0)],
            ..Analysis::default()
        };
        let reference: Vec<RefBout> = serde_json::from_value(serde_json::json!([
            {"start_s": 6.0, "end_s": 7.2, "initial_contacts": [
                {"t_s": 6.0, "side": "left"}, {"t_s": 6.6, "side": "right"},
                {"t_s": 7.2, "side": "left"}]}
        ]))
        .unwrap();
        let d = score_contacts(
            &ours,
            EventKind::InitialContact,
            &reference,
            &reference[0].initial_contacts,
        );
        assert_eq!((d.tp, d.fp, d.fn_, d.before_walk), (3, 1, 0, 2));
    }
}
