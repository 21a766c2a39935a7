//! The parameter estimator (sans-IO, streaming): pelvis samples and gait events in; steps,
//! strides and walking bouts out, each as soon as its last contact is known. A step's length
//! is the inverted pendulum's ([`crate::step_length`]); a stride runs from a contact to the next
//! of the same foot (stance, swing and double support from the final contacts between); a bout
//! is the contacts the detector put in one walking bout, summarised over its steady steps
//! ([`crate::bout`]), with the pelvis angles over the gait cycle ([`crate::pelvis`]). Method and
//! figures: `docs/gait-analysis.md`.
pub use crate::bout::{posture_change_deg, speed_over, steady};
pub use crate::step_length::{
    REFERENCE_EXCURSION_M, chord, excursion, heading_change, pendulum_step, step_length,
};
pub use gait_model::{Bout, Curve, Stat, Step, Stride};
use gait_model::{EventKind, GaitEvent, LeftOutBout, LeftOutReason, Operator, Side};

#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct EstimatorParams {
    /// Height of the sensor above the floor when standing (pendulum length), m.
    pub leg_length_m: f64,
    /// Multiplier of the pendulum's step length (the model underestimates: thesis −24 %).
    pub step_length_factor: f64,
    /// Exponent of the pendulum's step length relative to its value at a 3 cm excursion
    /// (`REFERENCE_EXCURSION_M`): 1 is the plain pendulum; above 1, large excursions give longer
    /// and small ones shorter steps than the pendulum does.
    pub step_length_exponent: f64,
    /// Bouts with fewer steps are not reported.
    pub min_bout_steps: usize,
    /// A step longer than this (s) is not a step (a pause inside a bout).
    pub max_step_s: f64,
    /// A step longer than this (s) counts in the cadence and the step and stride times but has
    /// no length: over a slow step the pelvis's excursion is no longer the pendulum's.
    pub max_length_step_s: f64,
    /// A step whose pelvis samples have a longer gap (s; lost samples) has no length: its
    /// excursion cannot be integrated.
    pub max_sample_gap_s: f64,
    /// A bout whose sensor tilted by more than this (degrees) from one stride to the next (the
    /// median over the bout) is not walking: a sensor on the lower back stays upright through
    /// walking and turning; one that is being handled does not.
    pub max_posture_change_deg: f64,
    /// A bout whose median pelvis excursion per step exceeds this fraction of the leg length is
    /// not walking: the inverted pendulum rises l·(1 − cos θ) over a step of 2·l·sin θ, so even
    /// a step as long as the leg (θ = 30°) rises 0.134·l, and the pelvis rises less than the
    /// pendulum (knee and pelvis flatten its path).
    pub max_excursion_leg_fraction: f64,
}

impl Default for EstimatorParams {
    fn default() -> Self {
        EstimatorParams {
            // ≈ 0.6 × 1.66 m, a typical adult's sensor height (mobgap-lab: 0.96–1.08 m).
            leg_length_m: 1.0,
            // K and the exponent fitted on mobgap-lab's strides (per-stride MAE, both references);
            // leave-one-participant-out they come out at 1.10/1.30, 1.09/1.30, 1.08/1.40 (README).
            step_length_factor: 1.09,
            step_length_exponent: 1.3,
            min_bout_steps: 4,
            // A severely impaired walker's steps last 1.5–2 s (ipol's MS patient: 37.6 steps/min
            // at EDSS 7). Leave one participant out over 1.5–2.5 s (mobgap-lab INDIP and ipol,
            // the mean of per-trial and bout cadence errors): 2.0 in sample, 2.0 / 1.75 held out.
            max_step_s: 2.0,
            // The bound the step lengths were fitted within (K and p, mobgap-lab): a slower
            // step's pendulum length read ipol's 20 m as 31 m.
            max_length_step_s: 1.5,
            // Five samples at 50 Hz, ten at 100 Hz: under a fifth of a step.
            max_sample_gap_s: 0.1,
            // mobgap-lab's bouts: medians 1.4–20.4°; BROAD's hand-held sensor (no walking): 44–129°
            // where it was turned (and 0–30° where it was only moved).
            max_posture_change_deg: 30.0,
            // mobgap-lab's bouts: medians 0.4–6.4 cm (l ≈ 1 m); BROAD's hand-held sensor: up to 38 cm.
            max_excursion_leg_fraction: 0.15,
        }
    }
}

/// Seconds of pelvis samples kept while no bout is open (an event needs the samples since the
/// contact before it; the detector gives it 2–6.85 s after its contact).
const IDLE_KEEP_S: f64 = 60.0;
/// A bout without an event for this long (in sample time) is over: a contact continues a bout
/// only within the detector's 3-s break and is published 2–6.85 s after it, so 30 s leaves a
/// live link's lag a wide margin. Closing it then keeps memory bounded through hours of sitting.
const IDLE_CLOSE_S: f64 = 30.0;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PelvisSample {
    pub t_s: f64,
    pub vertical_acc_mps2: f64,
    /// Angular velocity about the earth's vertical, rad/s (positive = turning left).
    pub yaw_rate_radps: f64,
    /// Obliquity, tilt, rotation (degrees).
    pub angles_deg: [f64; 3],
    /// The earth's vertical in the sensor frame (unit vector; `gait_model::quat::up_in_sensor`).
    pub up_in_sensor: [f64; 3],
}

/// What the estimator reads: the pelvis's motion, sample by sample, and the contacts found in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EstimatorInput {
    Sample(PelvisSample),
    Event(GaitEvent),
}

#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    Step(Step),
    Stride(Stride),
    Bout(Bout),
    /// A run of contacts that is not a walking bout (its steps were sent already).
    LeftOut(LeftOutBout),
}

#[derive(Debug, Default)]
struct OpenBout {
    index: u64,
    contacts: Vec<GaitEvent>,
    finals: Vec<GaitEvent>,
    steps: Vec<Step>,
    strides: Vec<Stride>,
    /// The latest time of its contacts and finals (kept as they arrive: asked every sample).
    last_event_s: f64,
}

pub struct ParameterEstimator {
    p: EstimatorParams,
    samples: std::collections::VecDeque<PelvisSample>,
    bout: Option<OpenBout>,
    /// The last bout closed, and what closing it out of a sample gave (returned with the next
    /// event or at the end).
    closed_bout: Option<u64>,
    /// The last event's number and bout (ours): a restarted event detector numbers its events
    /// and bouts from the start again, and its bouts are then counted on from ours.
    last_event: Option<(u64, u64)>,
    bout_base: u64,
    pending: Vec<Output>,
    step_index: u64,
    stride_index: u64,
    pub counters: EstimatorCounters,
}

/// Bouts of contacts the estimator does not report, by reason.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct EstimatorCounters {
    /// Fewer than `min_bout_steps` steps.
    pub short_bouts: u64,
    /// The sensor's tilt kept changing (`max_posture_change_deg`): not worn while walking.
    pub unsteady_posture_bouts: u64,
    /// The pelvis rose more than a walking step can (`max_excursion_leg_fraction`).
    pub implausible_excursion_bouts: u64,
    /// Events of a bout already closed (arrived over 30 s after its last one): dropped.
    pub late_events: u64,
    /// Times the event numbers went back (the event detector was restarted): its bouts from
    /// then on are new ones, not the closed bouts of the same number.
    pub detector_restarts: u64,
}

impl ParameterEstimator {
    pub fn new(p: EstimatorParams) -> Self {
        ParameterEstimator {
            p,
            samples: Default::default(),
            bout: None,
            closed_bout: None,
            last_event: None,
            bout_base: 0,
            pending: Vec::new(),
            step_index: 0,
            stride_index: 0,
            counters: EstimatorCounters::default(),
        }
    }

    pub fn params(&self) -> &EstimatorParams {
        &self.p
    }

    /// A pelvis sample (in time order). Give the events as they come (the detector's are at
    /// most seconds behind the samples): while no bout is open only the last 60 s of samples
    /// are kept, and a bout without an event for 30 s is closed.
    pub fn push_sample(&mut self, s: PelvisSample) {
        // The event detector skips the same samples (a NaN yaw rate would make a NaN heading).
        if s.t_s.is_finite()
            && s.vertical_acc_mps2.is_finite()
            && s.yaw_rate_radps.is_finite()
            && self.samples.back().is_none_or(|b| s.t_s > b.t_s)
        {
            self.samples.push_back(s);
            let idle = self
                .bout
                .as_ref()
                .is_some_and(|b| s.t_s - b.last_event_s > IDLE_CLOSE_S);
            if idle && let Some(b) = self.bout.take() {
                let closed = self.close(b);
                self.pending.extend(closed);
            }
            // Outside a bout only the last seconds can still be needed: hours of sitting must
            // not pile up.
            if self.bout.is_none() {
                let keep_from = s.t_s - IDLE_KEEP_S;
                while self.samples.front().is_some_and(|x| x.t_s < keep_from) {
                    self.samples.pop_front();
                }
            }
        }
    }

    /// A gait event (in time order); returns what it completed.
    pub fn push_event(&mut self, mut e: GaitEvent) -> Vec<Output> {
        let mut out = std::mem::take(&mut self.pending);
        if let Some((index, bout)) = self.last_event
            && e.index < index
        {
            self.counters.detector_restarts += 1;
            self.bout_base = (bout + 1).saturating_sub(e.bout);
        }
        e.bout += self.bout_base;
        self.last_event = Some((e.index, e.bout));
        if self.closed_bout.is_some_and(|c| e.bout <= c) {
            self.counters.late_events += 1;
            return out;
        }
        if self.bout.as_ref().is_some_and(|b| b.index != e.bout)
            && let Some(b) = self.bout.take()
        {
            out.extend(self.close(b));
        }
        let bout = self.bout.get_or_insert_with(|| OpenBout {
            index: e.bout,
            last_event_s: f64::NEG_INFINITY,
            ..Default::default()
        });
        bout.last_event_s = bout.last_event_s.max(e.t_s);
        match e.kind {
            EventKind::FinalContact => bout.finals.push(e),
            EventKind::InitialContact => {
                bout.contacts.push(e);
                out.extend(self.contact());
            }
        }
        out
    }

    /// Ends the input: closes the open bout.
    pub fn finish(&mut self) -> Vec<Output> {
        let mut out = std::mem::take(&mut self.pending);
        if let Some(b) = self.bout.take() {
            out.extend(self.close(b));
        }
        out
    }

    fn contact(&mut self) -> Vec<Output> {
        let mut out = Vec::new();
        let p = self.p;
        let Some(bout) = self.bout.as_mut() else {
            return out;
        };
        let n = bout.contacts.len();
        if n < 2 {
            return out;
        }
        let (a, b) = (bout.contacts[n - 2], bout.contacts[n - 1]);
        let duration = b.t_s - a.t_s;
        if duration > p.max_step_s {
            return out;
        }
        // Between the same phase of the two steps (the smoothed onsets), where the pelvis's
        // vertical velocity repeats: the impacts' own onsets lie up to 4 % of a step before
        // and 11 % after it, a different delay each step.
        let excursion = (duration <= p.max_length_step_s)
            .then(|| {
                excursion(
                    &self.samples,
                    a.boundary_s,
                    b.boundary_s,
                    p.max_sample_gap_s,
                )
            })
            .flatten();
        let heading = heading_change(&self.samples, a.t_s, b.t_s);
        // The pendulum gives the distance travelled along the path; a turning step ends nearer
        // its start: the chord of an arc turning by the heading change.
        let length = excursion
            .map(|h| step_length(&p, h, heading))
            .unwrap_or(f64::NAN);
        self.step_index += 1;
        let step = Step {
            index: self.step_index,
            bout: bout.index,
            side: b.side,
            start_s: a.t_s,
            end_s: b.t_s,
            duration_s: duration,
            length_m: length,
            excursion_m: excursion.unwrap_or(f64::NAN),
            heading_change_deg: heading.to_degrees(),
        };
        bout.steps.push(step);
        out.push(Output::Step(step));
        if n >= 3 {
            let c0 = bout.contacts[n - 3];
            let (s1, s2) = (bout.steps.len().checked_sub(2).map(|i| bout.steps[i]), step);
            if let Some(s1) = s1.filter(|s| s.start_s == c0.t_s) {
                let fc_in = |from: f64, to: f64| {
                    bout.finals
                        .iter()
                        .find(|f| f.t_s > from && f.t_s < to)
                        .map(|f| f.t_s)
                };
                let own_final = fc_in(a.t_s, b.t_s);
                let other_final = fc_in(c0.t_s, a.t_s);
                let stance = own_final.map(|f| f - c0.t_s);
                let swing = own_final.map(|f| b.t_s - f);
                let double_support = match (other_final, own_final) {
                    (Some(o), Some(f)) => Some((o - c0.t_s) + (f - a.t_s)),
                    _ => None,
                };
                let length = s1.length_m + s2.length_m;
                let duration = b.t_s - c0.t_s;
                self.stride_index += 1;
                let stride = Stride {
                    index: self.stride_index,
                    bout: bout.index,
                    side: c0.side,
                    start_s: c0.t_s,
                    end_s: b.t_s,
                    length_m: length,
                    duration_s: duration,
                    speed_mps: length / duration,
                    stance_s: stance,
                    swing_s: swing,
                    double_support_s: double_support,
                };
                bout.strides.push(stride);
                out.push(Output::Stride(stride));
            }
        }
        // Keep the samples of the open bout only (pelvis curves), bounded to 10 minutes.
        let keep_from = bout.contacts[0].t_s.max(b.t_s - 600.0) - 1.0;
        while self.samples.front().is_some_and(|s| s.t_s < keep_from) {
            self.samples.pop_front();
        }
        out
    }

    fn close(&mut self, b: OpenBout) -> Vec<Output> {
        self.closed_bout = Some(b.index);
        let (Some(first_step), Some(last_step)) = (b.steps.first(), b.steps.last()) else {
            return Vec::new();
        };
        let left_out = |reason| {
            vec![Output::LeftOut(LeftOutBout {
                index: b.index,
                start_s: first_step.start_s,
                end_s: last_step.end_s,
                n_steps: b.steps.len(),
                reason,
            })]
        };
        if b.steps.len() < self.p.min_bout_steps {
            self.counters.short_bouts += 1;
            return left_out(LeftOutReason::TooFewSteps);
        }
        if posture_change_deg(&self.samples, &b.strides) > self.p.max_posture_change_deg {
            self.counters.unsteady_posture_bouts += 1;
            return left_out(LeftOutReason::UnsteadyPosture);
        }
        let mut excursions: Vec<f64> = b
            .steps
            .iter()
            .map(|s| s.excursion_m)
            .filter(|h| h.is_finite())
            .collect();
        excursions.sort_by(f64::total_cmp);
        if excursions
            .get(excursions.len() / 2)
            .is_some_and(|&h| h > self.p.max_excursion_leg_fraction * self.p.leg_length_m)
        {
            self.counters.implausible_excursion_bouts += 1;
            return left_out(LeftOutReason::ImplausibleExcursion);
        }
        // The bout spans its steps: a contact that begins no step (one that follows a pause
        // longer than a step) is not walking.
        let (start, end) = (first_step.start_s, last_step.end_s);
        let steady: Vec<&Step> = steady(&b.steps).iter().collect();
        let (first, last) = (steady[0].start_s, steady[steady.len() - 1].end_s);
        let steady_strides: Vec<&Stride> = b
            .strides
            .iter()
            .filter(|s| s.start_s >= first && s.end_s <= last)
            .collect();
        let steady_strides = if steady_strides.is_empty() {
            b.strides.iter().collect()
        } else {
            steady_strides
        };
        let step_time = Stat::of(steady.iter().map(|s| s.duration_s));
        let by_side = |side: Side, f: &dyn Fn(&Step) -> f64| {
            Stat::of(steady.iter().filter(|s| s.side == side).map(|s| f(s))).mean
        };
        let asym = |l: f64, r: f64| 100.0 * (l - r).abs() / ((l + r) / 2.0);
        let stride_length = Stat::of(steady_strides.iter().map(|s| s.length_m));
        let stride_time = Stat::of(steady_strides.iter().map(|s| s.duration_s));
        let cadence = 60.0 / step_time.mean;
        let speed = if b.strides.is_empty() {
            speed_over(steady.iter().map(|s| (s.length_m, s.duration_s)))
        } else {
            speed_over(steady_strides.iter().map(|s| (s.length_m, s.duration_s)))
        };
        let pelvis = self.curves(&b);
        vec![Output::Bout(Bout {
            index: b.index,
            start_s: start,
            end_s: end,
            n_steps: b.steps.len(),
            n_strides: b.strides.len(),
            cadence_steps_per_min: cadence,
            walking_speed_mps: speed,
            stride_length_m: stride_length,
            step_length_m: Stat::of(steady.iter().map(|s| s.length_m)),
            step_time_s: step_time,
            stride_time_s: stride_time,
            stance_s: Stat::of(steady_strides.iter().filter_map(|s| s.stance_s)),
            swing_s: Stat::of(steady_strides.iter().filter_map(|s| s.swing_s)),
            stance_percent: Stat::of(
                steady_strides
                    .iter()
                    .filter_map(|s| s.stance_s.map(|x| 100.0 * x / s.duration_s)),
            ),
            double_support_s: Stat::of(steady_strides.iter().filter_map(|s| s.double_support_s)),
            step_time_cv_percent: 100.0 * step_time.sd / step_time.mean,
            step_time_asymmetry_percent: asym(
                by_side(Side::Left, &|s| s.duration_s),
                by_side(Side::Right, &|s| s.duration_s),
            ),
            step_length_asymmetry_percent: asym(
                by_side(Side::Left, &|s| s.length_m),
                by_side(Side::Right, &|s| s.length_m),
            ),
            pelvis,
        })]
    }

    /// Pelvis angles over the normalised gait cycle of each foot: its strides from the 2nd
    /// contact of the bout (the first is a start-up step), each resampled to 0..100 %; rotation
    /// relative to the stride's heading (its turning removed). Left and right cycles are averaged apart:
    /// obliquity and rotation are mirror images in the two feet's cycles, so one mean of both
    /// would cancel them.    /// The pelvis angles over the gait cycle of the bout's strides (see [`crate::pelvis`]).
    fn curves(&self, b: &OpenBout) -> Vec<Curve> {
        crate::pelvis::cycle_curves(&self.samples, &b.steps, &b.strides)
    }
}

impl Operator for ParameterEstimator {
    type Input = EstimatorInput;
    type Output = Output;

    fn push(&mut self, input: EstimatorInput, out: &mut Vec<Output>) {
        match input {
            EstimatorInput::Sample(s) => self.push_sample(s),
            EstimatorInput::Event(e) => out.extend(self.push_event(e)),
        }
    }

    fn finish(&mut self, out: &mut Vec<Output>) {
        out.extend(ParameterEstimator::finish(self));
    }
}

#[cfg(test)]
mod tests;
