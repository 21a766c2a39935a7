//! The parameter-estimator core. Sans-IO and streaming: pelvis samples (time, vertical
//! acceleration, pelvis angles) and gait events in; steps, strides and walking bouts out, each as
//! soon as its last contact is known.
//!
//! - Step length by the inverted pendulum (Zijlstra & Hof 2003): 2·√(2·l·h − h²)·K, l the height
//!   of the sensor above the floor (leg length), h the vertical excursion of the pelvis during the
//!   step. h comes from double integration of the vertical acceleration over the step itself with
//!   the constraints of periodic walking: no net velocity change and no net height change over a
//!   step (linear trends removed), the mean vertical velocity zero. This replaces the thesis's
//!   0.4 Hz high-pass filters (whose phase lag and transients bias h on short walks) and needs no
//!   samples beyond the step, so live and offline results are identical. The pendulum's length
//!   is then raised to an exponent about its value at a 3 cm excursion, L₀·(L/L₀)^p: on
//!   mobgap-lab the pendulum under-estimates long and over-estimates short steps (the ratio
//!   reference/pendulum grows with h, r = 0.45 on straight strides).
//!   A turning step is shortened to the chord of its arc, sin(θ/2)/(θ/2) for a heading change θ
//!   over the step (the yaw rate integrated): the pendulum measures the path, a step length is
//!   the distance between the feet.
//! - Strides: from a contact to the next contact of the same foot; stance = the foot's final
//!   contact − its initial contact, swing = the next initial contact − the final contact, double
//!   support = both feet on the ground (thesis eq. 3.19–3.22).
//! - Bouts: contacts the event detector put in one walking bout; summary = means, SDs, CV and
//!   left/right asymmetry; pelvis angles over the normalised cycle (101 points, from the 2nd contact).
pub use gait_model::{Bout, Curve, Stat, Step, Stride};
use gait_model::{EventKind, GaitEvent, Operator, Side};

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
            max_step_s: 1.5,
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
}

#[derive(Debug, Default)]
struct OpenBout {
    index: u64,
    contacts: Vec<GaitEvent>,
    finals: Vec<GaitEvent>,
    steps: Vec<Step>,
    strides: Vec<Stride>,
}

pub struct ParameterEstimator {
    p: EstimatorParams,
    samples: std::collections::VecDeque<PelvisSample>,
    bout: Option<OpenBout>,
    /// The last bout closed, and what closing it out of a sample gave (returned with the next
    /// event or at the end).
    closed_bout: Option<u64>,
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
}

impl ParameterEstimator {
    pub fn new(p: EstimatorParams) -> Self {
        ParameterEstimator {
            p,
            samples: Default::default(),
            bout: None,
            closed_bout: None,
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
            let idle = self.bout.as_ref().is_some_and(|b| {
                let last = b.contacts.iter().chain(&b.finals).map(|e| e.t_s);
                s.t_s - last.fold(f64::NEG_INFINITY, f64::max) > IDLE_CLOSE_S
            });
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
    pub fn push_event(&mut self, e: GaitEvent) -> Vec<Output> {
        let mut out = std::mem::take(&mut self.pending);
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
            ..Default::default()
        });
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
        let excursion = excursion(&self.samples, a.t_s, b.t_s, p.max_sample_gap_s);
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
        if b.steps.len() < self.p.min_bout_steps {
            self.counters.short_bouts += 1;
            return Vec::new();
        }
        if posture_change_deg(&self.samples, &b.strides) > self.p.max_posture_change_deg {
            self.counters.unsteady_posture_bouts += 1;
            return Vec::new();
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
            return Vec::new();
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
    /// would cancel them.
    fn curves(&self, b: &OpenBout) -> Vec<Curve> {
        [Side::Left, Side::Right]
            .into_iter()
            .flat_map(|side| {
                let strides: Vec<&Stride> = b
                    .strides
                    .iter()
                    .filter(|s| s.side == side)
                    .filter(|s| b.steps.first().is_some_and(|f| s.start_s > f.start_s))
                    .collect();
                self.side_curves(side, &strides)
            })
            .collect()
    }

    fn side_curves(&self, side: Side, strides: &[&Stride]) -> Vec<Curve> {
        let names = ["obliquity", "tilt", "rotation"];
        let mut cycles: Vec<[Vec<f64>; 3]> = Vec::new();
        for s in strides {
            let within: Vec<&PelvisSample> = between(&self.samples, s.start_s, s.end_s).collect();
            if within.len() < 10 {
                continue;
            }
            let mut curves: [Vec<f64>; 3] = Default::default();
            for (k, curve) in curves.iter_mut().enumerate() {
                // Unwrap the angle so a heading near ±180° does not jump.
                let mut values: Vec<f64> = Vec::with_capacity(within.len());
                for x in &within {
                    let mut v = x.angles_deg[k];
                    if let Some(prev) = values.last() {
                        while v - prev > 180.0 {
                            v -= 360.0;
                        }
                        while v - prev < -180.0 {
                            v += 360.0;
                        }
                    }
                    values.push(v);
                }
                *curve = (0..=100)
                    .map(|pct| {
                        let t = s.start_s + (s.end_s - s.start_s) * pct as f64 / 100.0;
                        interpolate(&within, &values, t)
                    })
                    .collect();
                if k == 2 {
                    // Rotation about the stride's own heading: a cycle ends where it began, so
                    // the line from 0 % to 100 % is the walk turning (a curve, a turn), not the
                    // pelvis rotating; without it, then about the mean.
                    let (first, last) = (curve[0], curve[100]);
                    for (i, v) in curve.iter_mut().enumerate() {
                        *v -= first + (last - first) * i as f64 / 100.0;
                    }
                    let mean = curve.iter().sum::<f64>() / curve.len() as f64;
                    for v in curve.iter_mut() {
                        *v -= mean;
                    }
                }
            }
            cycles.push(curves);
        }
        (0..3)
            .map(|k| {
                let (mean, sd) = (0..=100)
                    .map(|i| {
                        let st = Stat::of(cycles.iter().map(|c| c[k][i]));
                        (st.mean, st.sd)
                    })
                    .unzip();
                Curve {
                    angle: names[k],
                    side,
                    mean_deg: mean,
                    sd_deg: sd,
                    cycles: cycles.len(),
                }
            })
            .collect()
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

fn interpolate(samples: &[&PelvisSample], values: &[f64], t: f64) -> f64 {
    let i = samples.partition_point(|s| s.t_s < t);
    if i == 0 {
        return values[0];
    }
    if i >= samples.len() {
        return values[values.len() - 1];
    }
    let (a, b) = (samples[i - 1].t_s, samples[i].t_s);
    let w = if b > a { (t - a) / (b - a) } else { 0.0 };
    values[i - 1] + w * (values[i] - values[i - 1])
}

/// The excursion at which the exponent leaves the pendulum's step length unchanged (a typical
/// adult's 3 cm: mobgap-lab's median step is 3.1 cm).
pub const REFERENCE_EXCURSION_M: f64 = 0.03;

/// Distance over time of the (length, duration) pieces — steps or strides — that have a length:
/// one without (lost samples) leaves out its time too. NaN when none has.
pub fn speed_over(pieces: impl IntoIterator<Item = (f64, f64)>) -> f64 {
    let (distance, time) = pieces
        .into_iter()
        .filter(|(length, _)| length.is_finite())
        .fold((0.0, 0.0), |(d, t), (length, duration)| {
            (d + length, t + duration)
        });
    distance / time
}

/// How much the sensor's tilt changes from one stride to the next: the median over consecutive
/// strides of the angle (degrees) between their mean vertical in the sensor frame. A whole
/// stride averages out the pelvis's own oscillation, so a worn sensor gives a few degrees.
/// 0 with fewer than two strides (nothing to compare).
pub fn posture_change_deg(
    samples: &std::collections::VecDeque<PelvisSample>,
    strides: &[Stride],
) -> f64 {
    let mean_up = |s: &Stride| {
        let mut m = [0.0; 3];
        for p in between(samples, s.start_s, s.end_s) {
            for (a, v) in m.iter_mut().zip(p.up_in_sensor) {
                *a += v;
            }
        }
        m
    };
    // Each stride against the one that starts where it ends (strides overlap by a step).
    let mut angles: Vec<f64> = strides
        .iter()
        .filter_map(|a| {
            let b = strides.iter().find(|b| b.start_s == a.end_s)?;
            let (u, v) = (mean_up(a), mean_up(b));
            let dot: f64 = u.iter().zip(&v).map(|(x, y)| x * y).sum();
            let norm = |w: &[f64; 3]| w.iter().map(|x| x * x).sum::<f64>().sqrt();
            let cos = dot / (norm(&u) * norm(&v));
            cos.is_finite()
                .then(|| cos.clamp(-1.0, 1.0).acos().to_degrees())
        })
        .collect();
    if angles.is_empty() {
        return 0.0;
    }
    angles.sort_by(f64::total_cmp);
    angles[angles.len() / 2]
}

/// A bout's steps in steady state: without its first and last step (gait initiation and
/// termination) when it has four or more.
pub fn steady<T>(steps: &[T]) -> &[T] {
    if steps.len() >= 4 {
        &steps[1..steps.len() - 1]
    } else {
        steps
    }
}

/// The inverted pendulum's step length (Zijlstra & Hof 2003) for a pendulum of length `l` whose
/// top rises and falls by `h`: 2·√(2lh − h²).
pub fn pendulum_step(l: f64, h: f64) -> f64 {
    2.0 * (2.0 * l * h - h * h).max(0.0).sqrt()
}

/// A step's length from the pelvis's excursion `h` (m) and heading change (rad) over it.
pub fn step_length(p: &EstimatorParams, h: f64, heading: f64) -> f64 {
    let pendulum = pendulum_step(p.leg_length_m, h);
    let relative = pendulum / pendulum_step(p.leg_length_m, REFERENCE_EXCURSION_M);
    p.step_length_factor * pendulum * relative.powf(p.step_length_exponent - 1.0) * chord(heading)
}

/// The samples from `from` to `to` (inclusive) of a time-ordered buffer.
fn between(
    samples: &std::collections::VecDeque<PelvisSample>,
    from: f64,
    to: f64,
) -> impl Iterator<Item = &PelvisSample> {
    let first = samples.partition_point(|s| s.t_s < from);
    samples.range(first..).take_while(move |s| s.t_s <= to)
}

/// Heading change (rad) between two times: the yaw rate integrated (trapezoids).
pub fn heading_change(
    samples: &std::collections::VecDeque<PelvisSample>,
    from: f64,
    to: f64,
) -> f64 {
    let mut angle = 0.0;
    let mut prev: Option<&PelvisSample> = None;
    for s in between(samples, from, to) {
        if let Some(p) = prev {
            angle += 0.5 * (s.yaw_rate_radps + p.yaw_rate_radps) * (s.t_s - p.t_s);
        }
        prev = Some(s);
    }
    angle
}

/// Chord of a unit-length arc turning by `angle` (rad): sin(θ/2)/(θ/2), 1 when straight.
pub fn chord(angle: f64) -> f64 {
    let half = 0.5 * angle.abs().min(std::f64::consts::PI);
    if half < 1e-6 { 1.0 } else { half.sin() / half }
}

/// Vertical excursion (peak to peak, m) of the pelvis between two contacts: the acceleration
/// integrated twice over the step with its net velocity and height change removed.
pub fn excursion(
    samples: &std::collections::VecDeque<PelvisSample>,
    from: f64,
    to: f64,
    max_gap_s: f64,
) -> Option<f64> {
    let within: Vec<&PelvisSample> = between(samples, from, to).collect();
    let (Some(first), Some(last)) = (within.first(), within.last()) else {
        return None;
    };
    let gap_at_an_end = first.t_s - from > max_gap_s || to - last.t_s > max_gap_s;
    if within.len() < 5
        || gap_at_an_end
        || within.windows(2).any(|w| w[1].t_s - w[0].t_s > max_gap_s)
    {
        return None;
    }
    let t: Vec<f64> = within.iter().map(|s| s.t_s - from).collect();
    let a: Vec<f64> = within.iter().map(|s| s.vertical_acc_mps2).collect();
    let integrate = |x: &[f64]| {
        let mut out = vec![0.0; x.len()];
        for i in 1..x.len() {
            out[i] = out[i - 1] + 0.5 * (x[i] + x[i - 1]) * (t[i] - t[i - 1]);
        }
        out
    };
    let detrend = |x: &mut [f64]| {
        let (t0, t1) = (t[0], t[t.len() - 1]);
        let (x0, x1) = (x[0], x[x.len() - 1]);
        for (v, ti) in x.iter_mut().zip(&t) {
            *v -= x0 + (x1 - x0) * (ti - t0) / (t1 - t0);
        }
    };
    let mut v = integrate(&a);
    detrend(&mut v);
    let duration = t[t.len() - 1];
    let mean_v = integrate(&v)[v.len() - 1] / duration;
    for x in &mut v {
        *x -= mean_v;
    }
    let mut d = integrate(&v);
    detrend(&mut d);
    let (lo, hi) = d
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    Some(hi - lo)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An initial contact of bout 1 at a 0.55-s step period.
    fn contact(t_s: f64, side: Side) -> GaitEvent {
        GaitEvent {
            t_s,
            kind: EventKind::InitialContact,
            side,
            bout: 1,
            index: 0,
            step_period_s: 0.55,
            decided_at_s: t_s,
            side_confidence: 1.0,
        }
    }

    /// Vertical acceleration of a 4-cm pelvis bounce at a 0.55-s step period.
    fn bounce(t: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI / 0.55;
        -0.02 * w * w * (w * t).cos()
    }

    /// The bouts (and the counters) of nine contacts 0.55 s apart over pelvis samples `at` gives.
    fn walk_bouts(at: impl Fn(f64) -> PelvisSample) -> (Vec<Bout>, EstimatorCounters) {
        let times: Vec<f64> = (0..9).map(|k| 1.0 + 0.55 * k as f64).collect();
        bouts_of(&times, |t| Some(at(t)))
    }

    /// The bouts of alternating contacts at `times` over the samples `at` gives (None: lost).
    fn bouts_of(
        times: &[f64],
        at: impl Fn(f64) -> Option<PelvisSample>,
    ) -> (Vec<Bout>, EstimatorCounters) {
        let mut core = ParameterEstimator::new(EstimatorParams::default());
        for i in 0..=1000 {
            if let Some(s) = at(i as f64 / 100.0) {
                core.push_sample(s);
            }
        }
        let mut out = Vec::new();
        for (k, &t) in times.iter().enumerate() {
            let side = if k % 2 == 0 { Side::Left } else { Side::Right };
            out.extend(core.push_event(contact(t, side)));
        }
        out.extend(core.finish());
        let bouts = out
            .into_iter()
            .filter_map(|o| match o {
                Output::Bout(b) => Some(b),
                _ => None,
            })
            .collect();
        (bouts, core.counters)
    }

    /// A pelvis sample of the 4-cm bounce (times `scale`), the sensor's vertical tilted by
    /// `tilt_deg` about its x axis.
    fn pelvis(t: f64, scale: f64, tilt_deg: f64) -> PelvisSample {
        let a = tilt_deg.to_radians();
        PelvisSample {
            t_s: t,
            vertical_acc_mps2: scale * bounce(t),
            yaw_rate_radps: 0.0,
            angles_deg: [0.0; 3],
            up_in_sensor: [0.0, a.sin(), a.cos()],
        }
    }

    #[test]
    fn a_sensor_that_keeps_tilting_is_not_walking() {
        // Worn: the trunk sways ±5° (0.3 Hz) — one bout.
        let sway = |t: f64| 5.0 * (2.0 * std::f64::consts::PI * 0.3 * t).sin();
        let (bouts, counters) = walk_bouts(|t| pelvis(t, 1.0, sway(t)));
        assert_eq!((bouts.len(), counters.unsteady_posture_bouts), (1, 0));
        // Turned in the hand at 40 °/s (44° from one 1.1-s stride to the next): left out, counted.
        let turned = |t: f64| pelvis(t, 1.0, 40.0 * t);
        let (bouts, counters) = walk_bouts(turned);
        assert!(bouts.is_empty(), "{bouts:?}");
        assert_eq!(counters.unsteady_posture_bouts, 1);
        let samples = (0..=300).map(|i| turned(i as f64 / 100.0)).collect();
        let change = posture_change_deg(&samples, &[stride_at(0.0), stride_at(1.1)]);
        assert!((change - 44.0).abs() < 0.5, "{change}");
    }

    /// A stride of 1.1 s from `t_s` (only its times matter here).
    fn stride_at(t_s: f64) -> Stride {
        Stride {
            index: 0,
            bout: 1,
            side: Side::Left,
            start_s: t_s,
            end_s: t_s + 1.1,
            length_m: f64::NAN,
            duration_s: 1.1,
            speed_mps: f64::NAN,
            stance_s: None,
            swing_s: None,
            double_support_s: None,
        }
    }

    #[test]
    fn bout_speed_is_the_distance_over_the_time_of_the_same_strides() {
        // Steps of 0.55 s but one of 0.8 s whose samples were lost (0.2 s gap): its two strides
        // (1.35 s) have no length, so their time is not walking time of the strides measured.
        let mut times: Vec<f64> = (0..5).map(|k| 1.0 + 0.55 * k as f64).collect();
        times.extend((0..6).map(|k| 1.0 + 0.55 * 4.0 + 0.8 + 0.55 * k as f64));
        let lost = |t: f64| t > 3.4 && t < 3.6;
        let (bouts, _) = bouts_of(&times, |t| (!lost(t)).then(|| pelvis(t, 1.0, 0.0)));
        let [bout] = bouts.as_slice() else {
            panic!("{bouts:?}")
        };
        assert!(bout.stride_length_m.count >= 4, "{bout:?}");
        let speed = bout.stride_length_m.mean / 1.1;
        assert!((bout.walking_speed_mps - speed).abs() < 1e-9, "{bout:?}");
    }

    #[test]
    fn hours_without_walking_keep_memory_bounded() {
        // A walk, then two hours of sitting: the bout is closed 30 s after its last event and
        // reported as without the sitting; the samples kept stay at a minute.
        let times: Vec<f64> = (0..9).map(|k| 1.0 + 0.55 * k as f64).collect();
        let (expected, _) = bouts_of(&times, |t| Some(pelvis(t, 1.0, 0.0)));
        let mut core = ParameterEstimator::new(EstimatorParams::default());
        let mut out = Vec::new();
        let mut events = times.iter().enumerate().peekable();
        let mut most = 0;
        for i in 0..(2 * 3600 * 100) {
            let t = i as f64 / 100.0;
            core.push_sample(pelvis(t, if t < 7.0 { 1.0 } else { 0.0 }, 0.0));
            // Each contact is given 2 s after it, as the detector does.
            while let Some((k, &tc)) = events.next_if(|(_, tc)| **tc + 2.0 <= t) {
                let side = if k % 2 == 0 { Side::Left } else { Side::Right };
                out.extend(core.push_event(contact(tc, side)));
            }
            most = most.max(core.samples.len());
        }
        assert!(most <= 60 * 100 + 1, "{most} samples kept");
        out.extend(core.finish());
        let bouts: Vec<Bout> = out
            .into_iter()
            .filter_map(|o| match o {
                Output::Bout(b) => Some(b),
                _ => None,
            })
            .collect();
        // (Debug text: the bouts hold NaN, which is not equal to itself.)
        assert_eq!(bouts.len(), 1);
        assert!(
            format!("{bouts:?}") == format!("{expected:?}"),
            "{:?}",
            bouts[0].n_steps
        );
        // An event of the closed bout (a live link's extreme lag): dropped and counted.
        assert!(core.push_event(contact(100.0, Side::Left)).is_empty());
        assert_eq!(core.counters.late_events, 1);
    }

    #[test]
    fn a_pelvis_rising_more_than_a_walking_step_can_is_not_walking() {
        // 4 cm a step: one bout; 20 cm (over 0.15 of the 1-m leg): left out, counted.
        let (bouts, counters) = walk_bouts(|t| pelvis(t, 1.0, 0.0));
        assert_eq!((bouts.len(), counters.implausible_excursion_bouts), (1, 0));
        let (bouts, counters) = walk_bouts(|t| pelvis(t, 5.0, 0.0));
        assert!(bouts.is_empty(), "{bouts:?}");
        assert_eq!(counters.implausible_excursion_bouts, 1);
    }

    #[test]
    fn the_exponent_stretches_the_pendulum_about_a_3_cm_excursion() {
        let p = EstimatorParams::default();
        let plain = EstimatorParams {
            step_length_exponent: 1.0,
            ..p
        };
        // At the reference excursion every exponent gives K × the pendulum: 2·√(2·1·0.03 − 0.03²).
        let at = |q: &EstimatorParams, h: f64| step_length(q, h, 0.0);
        let pendulum_3cm = 2.0 * (0.06f64 - 0.0009).sqrt();
        assert!((at(&p, 0.03) - p.step_length_factor * pendulum_3cm).abs() < 1e-12);
        assert!((at(&plain, 0.03) - at(&p, 0.03)).abs() < 1e-12);
        // Above it longer, below it shorter than the plain pendulum; zero stays zero.
        assert!(at(&p, 0.05) > at(&plain, 0.05) && at(&p, 0.015) < at(&plain, 0.015));
        assert_eq!(at(&p, 0.0), 0.0);
        // A turning step is the same chord of it.
        let turning = step_length(&p, 0.05, std::f64::consts::FRAC_PI_2);
        assert!((turning / at(&p, 0.05) - 0.900_316).abs() < 1e-6);
    }

    #[test]
    fn a_turning_step_is_the_chord_of_its_arc() {
        // 90° over a step at a constant 1.5 rad/s: θ = π/2, chord = sin(π/4)/(π/4) = 0.9003.
        let rate = 1.5;
        let duration = std::f64::consts::FRAC_PI_2 / rate;
        let samples: std::collections::VecDeque<PelvisSample> = (0..=100)
            .map(|i| PelvisSample {
                t_s: duration * i as f64 / 100.0,
                vertical_acc_mps2: 0.0,
                yaw_rate_radps: rate,
                angles_deg: [0.0; 3],
                up_in_sensor: [0.0, 0.0, 1.0],
            })
            .collect();
        let theta = heading_change(&samples, 0.0, duration);
        assert!(
            (theta - std::f64::consts::FRAC_PI_2).abs() < 1e-9,
            "{theta}"
        );
        assert!((chord(theta) - 0.900_316).abs() < 1e-6, "{}", chord(theta));
        // Straight, either direction, and a full turn in place (bounded at half a turn).
        assert_eq!(chord(0.0), 1.0);
        assert_eq!(chord(-theta), chord(theta));
        assert!((chord(2.0 * std::f64::consts::TAU) - 2.0 / std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn a_sample_without_a_yaw_rate_is_skipped_not_a_nan_step() {
        let mut core = ParameterEstimator::new(EstimatorParams::default());
        for i in 0..=110 {
            let t = i as f64 / 100.0;
            core.push_sample(PelvisSample {
                t_s: t,
                vertical_acc_mps2: bounce(t),
                yaw_rate_radps: if i == 30 { f64::NAN } else { 0.0 },
                angles_deg: [0.0; 3],
                up_in_sensor: [0.0, 0.0, 1.0],
            });
        }
        assert!(core.push_event(contact(0.0, Side::Left)).is_empty());
        let out = core.push_event(contact(0.55, Side::Left));
        let [Output::Step(step)] = out.as_slice() else {
            panic!("{out:?}")
        };
        assert_eq!(step.heading_change_deg, 0.0);
        assert!(step.length_m.is_finite() && step.length_m > 0.3, "{step:?}");
    }

    #[test]
    fn a_step_with_lost_samples_has_no_length() {
        // 0.2 s lost at the start, in the middle or at the end of the step; 0.05 s is not enough.
        for (lost, has_length) in [
            (0..20, false),
            (20..40, false),
            (36..56, false),
            (20..25, true),
        ] {
            let mut core = ParameterEstimator::new(EstimatorParams::default());
            for i in (0..=110).filter(|i| !lost.contains(i)) {
                let t = i as f64 / 100.0;
                core.push_sample(PelvisSample {
                    t_s: t,
                    vertical_acc_mps2: bounce(t),
                    yaw_rate_radps: 0.0,
                    angles_deg: [0.0; 3],
                    up_in_sensor: [0.0, 0.0, 1.0],
                });
            }
            assert!(core.push_event(contact(0.0, Side::Left)).is_empty());
            let out = core.push_event(contact(0.55, Side::Left));
            let [Output::Step(step)] = out.as_slice() else {
                panic!("{out:?}")
            };
            assert_eq!(step.length_m.is_finite(), has_length, "{lost:?}: {step:?}");
        }
    }

    #[test]
    fn a_bout_spans_its_steps_not_a_contact_before_a_pause() {
        let mut core = ParameterEstimator::new(EstimatorParams::default());
        for i in 0..=800 {
            let t = i as f64 / 100.0;
            core.push_sample(PelvisSample {
                t_s: t,
                vertical_acc_mps2: bounce(t),
                yaw_rate_radps: 0.0,
                angles_deg: [0.0; 3],
                up_in_sensor: [0.0, 0.0, 1.0],
            });
        }
        // A contact, 2.2 s of standing (longer than a step), then eight steps of 0.55 s.
        let mut out = core.push_event(contact(1.0, Side::Right));
        for k in 0..9 {
            let side = if k % 2 == 0 { Side::Left } else { Side::Right };
            out.extend(core.push_event(contact(3.2 + 0.55 * k as f64, side)));
        }
        out.extend(core.finish());
        let bouts: Vec<&Bout> = out
            .iter()
            .filter_map(|o| match o {
                Output::Bout(b) => Some(b),
                _ => None,
            })
            .collect();
        let [bout] = bouts.as_slice() else {
            panic!("{bouts:?}")
        };
        assert_eq!(bout.n_steps, 8);
        assert!((bout.start_s - 3.2).abs() < 1e-9, "{}", bout.start_s);
        assert!(
            (bout.end_s - (3.2 + 8.0 * 0.55)).abs() < 1e-9,
            "{}",
            bout.end_s
        );
        assert!((bout.cadence_steps_per_min - 60.0 / 0.55).abs() < 1e-6);
    }

    #[test]
    fn pelvis_rotation_is_about_the_strides_heading_in_a_curve() {
        // Walking a curve (heading +30°/s) with the pelvis rotating ±4° at the stride period.
        let (step, amplitude) = (0.55, 4.0);
        let stride = 2.0 * step;
        let rotation = |t: f64| amplitude * (2.0 * std::f64::consts::PI * t / stride).sin();
        let mut core = ParameterEstimator::new(EstimatorParams::default());
        for i in 0..=1200 {
            let t = i as f64 / 100.0;
            core.push_sample(PelvisSample {
                t_s: t,
                vertical_acc_mps2: bounce(t),
                yaw_rate_radps: 30f64.to_radians(),
                angles_deg: [0.0, 0.0, 30.0 * t + rotation(t)],
                up_in_sensor: [0.0, 0.0, 1.0],
            });
        }
        let mut out = Vec::new();
        for k in 0..20 {
            let side = if k % 2 == 0 { Side::Right } else { Side::Left };
            out.extend(core.push_event(contact(0.5 + step * k as f64, side)));
        }
        out.extend(core.finish());
        let Some(Output::Bout(bout)) = out.iter().find(|o| matches!(o, Output::Bout(_))) else {
            panic!("no bout: {out:?}")
        };
        assert_eq!(bout.pelvis.len(), 6);
        for c in bout.pelvis.iter().filter(|c| c.angle == "rotation") {
            assert!(c.cycles >= 8, "{c:?}");
            // A right cycle starts at a right contact (t = 0.5 + 2k·step), a left one a step later.
            let start = if c.side == Side::Right {
                0.5
            } else {
                0.5 + step
            };
            for (i, v) in c.mean_deg.iter().enumerate() {
                let expected = rotation(start + stride * i as f64 / 100.0);
                assert!(
                    (v - expected).abs() < 0.2,
                    "{:?} {i} %: {v} vs {expected}",
                    c.side
                );
            }
        }
    }

    #[test]
    fn excursion_of_a_sinusoidal_bounce() {
        // Pelvis height h/2·cos(2π t / T) over one step: acceleration −h/2·(2π/T)²·cos(…).
        let (h, period) = (0.04, 0.55);
        let w = 2.0 * std::f64::consts::PI / period;
        let samples: std::collections::VecDeque<PelvisSample> = (0..=55)
            .map(|i| {
                let t = i as f64 / 100.0;
                PelvisSample {
                    t_s: t,
                    vertical_acc_mps2: -h / 2.0 * w * w * (w * t).cos() + 0.3,
                    yaw_rate_radps: 0.0,
                    angles_deg: [0.0; 3],
                    up_in_sensor: [0.0, 0.0, 1.0],
                }
            })
            .collect();
        let e = excursion(&samples, 0.0, 0.55, 0.1).unwrap();
        assert!((e - h).abs() < 0.002, "{e}");
    }
}
