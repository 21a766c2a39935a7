//! The event detector: walking, initial and final contacts, left/right and turns from the
//! pelvis's earth-frame vertical acceleration and yaw rate (McCamley et al. 2012, with its
//! parameters in seconds and scaled to the cadence as Caramia et al. 2019 propose). Sans-IO and
//! streaming: each 0.5 s of the stream is decided once 2 s of samples after it exist; a contact
//! is then held until the one after it has voted on its side. Walking = activity and step
//! periodicity of the 0.5–3 Hz band over a 3-s frame ([`gate`]), carried through a turn whose
//! irregular steps break the periodicity of a walk under way; a contact = the onset (steepest
//! rise) of each acceleration peak smoothed at 10 % of the step period; a final contact = the
//! steepest descent between two contacts; the side = where the trunk's sway velocity points at
//! the contact (towards the foot that lands), against the same band a step before and after,
//! its axis the body's when the axes are known, else learned over the session from the
//! band-passed yaw rate's sign (McCamley's rule), and which way along it is right weighed from
//! that rule (or the axes) and the inverted pendulum's forward; voted over the alternation of
//! the feet ([`sides`]).
//! Why each parameter is what it is, and the figures: `docs/gait-analysis.md`.
mod buffer;
mod gate;
mod sides;
mod smoothed;
mod turns;

use std::collections::VecDeque;

use gait_model::{GaitEvent, Side, Turn};
pub use sides::SideSign;
use sides::{SideCues, SideEvidence};

use crate::signal::{self, Kernels};
use buffer::Window;
use gate::Gate;
use smoothed::Smoothed;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionSample {
    pub t_s: f64,
    /// Earth-frame vertical acceleration without gravity, up positive, m/s².
    pub vertical_acc_mps2: f64,
    /// Angular velocity about the earth's vertical, rad/s (positive = turning left).
    pub yaw_rate_radps: f64,
    /// The earth-frame horizontal acceleration in the sensor's axes (body axes when the
    /// mounting is known), m/s² ([`gait_model::quat::horizontal_in_sensor`]): the trunk's sway,
    /// in a frame that turns with the body.
    pub horizontal_acc_mps2: [f64; 3],
    /// The earth's vertical in the sensor's axes ([`gait_model::quat::up_in_sensor`]): with the
    /// sway's axis it makes the forward direction whose sign the pendulum tells (the sides).
    pub up_in_sensor: [f64; 3],
}

/// The side a yaw-rate band value says (McCamley's sign: right when > 0).
fn side_of(band: f64) -> Side {
    if band > 0.0 {
        Side::Right
    } else if band < 0.0 {
        Side::Left
    } else {
        Side::Unknown
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Detection {
    Event(GaitEvent),
    Turn(Turn),
}

#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct DetectorParams {
    /// Interval decided at a time.
    pub hop_s: f64,
    /// Samples needed after an interval before it is decided (the live latency).
    pub lookahead_s: f64,
    /// Window of the walking/period analysis.
    pub frame_s: f64,
    /// Step periods considered (cadence 50–200 steps/min).
    pub min_step_s: f64,
    pub max_step_s: f64,
    /// Band-pass of the walking analysis: Gaussian σ of the smoothing and of the removed trend.
    pub band_low_s: f64,
    pub band_trend_s: f64,
    /// Walking needs this standard deviation of the band-passed vertical acceleration over the frame…
    pub min_activity_mps2: f64,
    /// …and this normalised autocorrelation at the step period.
    pub min_periodicity: f64,
    /// Gaussian σ as a fraction of the step period, and its bounds.
    pub smoothing_fraction: f64,
    pub min_smoothing_s: f64,
    pub max_smoothing_s: f64,
    /// The initial contact is the steepest rise within this time before the acceleration peak.
    pub onset_window_s: f64,
    /// A contact's prominence, as a fraction of the smoothed signal's standard deviation.
    pub prominence_fraction: f64,
    /// The contact reported is the impact's own onset: the steepest rise of the vertical
    /// acceleration smoothed over this fraction of the step period (as σ; 35 ms at a 0.55-s
    /// step, where `smoothing_fraction` gives 55 ms), from `impact_before_fraction` of a step
    /// before the smoothed onset to `impact_after_fraction` after it, where the walk is regular
    /// (the frame's periodicity at least `impact_min_periodicity`); elsewhere the smoothed
    /// onset. The steps are still divided at the smoothed onsets (`boundary_s`: the same phase
    /// of every step). 0: the smoothed onset everywhere.
    pub impact_smoothing_fraction: f64,
    pub impact_before_fraction: f64,
    pub impact_after_fraction: f64,
    pub impact_min_periodicity: f64,
    /// A longer pause than this between contacts ends the walking bout.
    pub max_break_s: f64,
    /// Samples lost in a gap up to this long (a radio drop-out) are filled by linear
    /// interpolation, since the windows count samples; a longer gap ends the stream's segment.
    pub max_gap_s: f64,
    /// Band-pass of the yaw rate and of the sway velocity for the side: Gaussian σ of the
    /// smoothing and of the trend.
    pub side_smoothing_s: f64,
    pub side_trend_s: f64,
    /// The sway velocity is the horizontal acceleration integrated with this leak (time
    /// constant): drift gone, the stride's sway kept.
    pub sway_leak_s: f64,
    /// The side of a contact is voted on by its own sway evidence and that of this many
    /// contacts before and after it (those of the other parity counting for the other side):
    /// feet alternate, so one contact's disturbed sway is outvoted. 0: each contact alone.
    pub side_vote_contacts: usize,
    /// Contacts further apart than this many step periods are not voted across: a contact may
    /// have been missed between them, and the alternation would then carry the wrong parity.
    pub side_chain_steps: f64,
    /// Gait initiation: standing still, the trunk's weight shift onto the stance foot before
    /// the first step (the anticipatory postural adjustment) makes a small acceleration peak
    /// that looks like a contact one step before the first one. A walking bout's first contact
    /// whose prominence is below this fraction of the median of the `initiation_steps`
    /// contacts after it is dropped, and the next one is tested in turn. 0 keeps every one.
    pub initiation_ratio: f64,
    pub initiation_steps: usize,
    /// Turns (El-Gohary et al. 2014, as in mobgap's TdElGohary).
    pub turn_smoothing_s: f64,
    pub turn_min_peak_dps: f64,
    pub turn_bound_dps: f64,
    pub turn_min_s: f64,
    pub turn_max_s: f64,
    pub turn_min_angle_deg: f64,
    /// A turn's steps are irregular (a U-turn's most), so the frame's periodicity fails
    /// while the person still walks. While the pelvis turns (an open turn past
    /// `turn_min_peak_dps`) and the last contact lies within this many step periods, walking
    /// goes on at the last contact's step period (with the three bounds below). 0: the
    /// periodicity alone decides.
    pub turn_continuation_steps: f64,
    /// …if that contact's bout has at least this many contacts (walking established)…
    pub turn_min_bout_contacts: usize,
    /// …and the sensor is as upright as then, within this angle (a handled sensor tilts, a
    /// worn one stays upright through a turn).
    pub turn_max_tilt_deg: f64,
    /// A contact found so needs a peak at least this fraction as prominent as the contact
    /// before it: a smaller one is the trunk's sway, not a step.
    pub turn_impact_ratio: f64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        DetectorParams {
            hop_s: 0.5,
            lookahead_s: 2.0,
            frame_s: 3.0,
            min_step_s: 0.3,
            max_step_s: 1.2,
            band_low_s: 0.05,
            band_trend_s: 0.3,
            min_activity_mps2: 0.1,
            min_periodicity: 0.3,
            smoothing_fraction: 0.1,
            min_smoothing_s: 0.03,
            max_smoothing_s: 0.25,
            onset_window_s: 0.25,
            prominence_fraction: 0.25,
            impact_smoothing_fraction: 0.064,
            impact_before_fraction: 0.036,
            impact_after_fraction: 0.11,
            impact_min_periodicity: 0.6,
            max_break_s: 3.0,
            max_gap_s: 1.0,
            side_smoothing_s: 0.1,
            side_trend_s: 1.0,
            sway_leak_s: 1.0,
            side_vote_contacts: 1,
            side_chain_steps: 1.5,
            initiation_ratio: 0.25,
            initiation_steps: 2,
            turn_smoothing_s: 0.3,
            turn_min_peak_dps: 15.0,
            turn_bound_dps: 5.0,
            turn_min_s: 0.5,
            turn_max_s: 10.0,
            turn_min_angle_deg: 45.0,
            turn_continuation_steps: 1.5,
            turn_min_bout_contacts: 4,
            turn_max_tilt_deg: 30.0,
            turn_impact_ratio: 0.5,
        }
    }
}

/// A contact as found, before the bout's opening test and the side vote.
#[derive(Debug, Clone, Copy)]
struct FoundContact {
    t_s: f64,
    /// The contact as reported: the impact's sharper onset near `t_s` (or `t_s`).
    impact_s: f64,
    cues: SideEvidence,
    step_period_s: f64,
    /// The acceleration peak's height above the lower of the minima a step before and after it.
    prominence: f64,
    /// The final contact before it (the steepest descent since the previous contact of its bout).
    fc_t_s: Option<f64>,
    bout: u64,
    /// No contact of its bout before it (or those before it were dropped).
    starts_bout: bool,
}

#[derive(Debug, Clone, Copy)]
struct LastContact {
    t_s: f64,
    step_period_s: f64,
    prominence: f64,
    /// Contacts of its bout up to and with it.
    bout_contacts: usize,
    /// The vertical in the sensor's axes when it was found.
    up: [f64; 3],
}

/// A contact waiting for the contacts after it to vote on its side (with the final contact
/// before it, whose side follows from the previous contact's).
#[derive(Debug, Clone, Copy)]
struct HeldContact {
    ic: GaitEvent,
    fc: Option<GaitEvent>,
    /// The final contact is the lifting of this contact's own foot (the first of a bout).
    fc_own_side: bool,
    /// The contact's own evidence: the band-passed sway velocity in the sensor's axes.
    sway: [f64; 3],
    released: bool,
}

#[derive(Debug, Clone, Copy)]
struct OpenTurn {
    start_s: f64,
    last_s: f64,
    angle_rad: f64,
    peak_dps: f64,
}

#[derive(Debug, Default, Clone, Copy, serde::Serialize)]
pub struct DetectorCounters {
    pub samples: u64,
    pub skipped_non_finite: u64,
    pub walking_hops: u64,
    pub hops: u64,
    pub initial_contacts: u64,
    pub final_contacts: u64,
    /// Peaks dropped as contacts for following the previous one by less than `min_step_s`.
    pub too_close_contacts: u64,
    /// Samples filled in gaps up to `max_gap_s`, and longer gaps (each ends a segment).
    pub interpolated_samples: u64,
    pub long_gaps: u64,
    pub turns: u64,
    /// Contacts whose side the neighbours' vote changed from their own yaw rate's.
    pub sides_outvoted: u64,
    /// Contacts whose side was decided with the session's sign against the yaw rule's reading
    /// of the sway (with axes: against the axes), the pendulum's forward having outweighed it.
    pub sides_against_yaw_rule: u64,
    /// A bout's first contacts dropped as the weight shift before the first step.
    pub initiation_dropped: u64,
    /// Hops taken as walking through a turn whose steps broke the periodicity
    /// (`turn_continuation_steps`).
    pub walking_through_turn_hops: u64,
}

pub struct EventDetector {
    p: DetectorParams,
    window: Window,
    fs: Option<f64>,
    t0: Option<f64>,
    /// Start of the next interval to decide.
    next_s: f64,
    last_ic: Option<LastContact>,
    /// A bout's first contacts, held until the ones after them show whether they are steps.
    opening: Vec<FoundContact>,
    /// The last contact handed to the side vote.
    last_chained_s: Option<f64>,
    /// The contacts since the last break of the alternation (those already released are kept
    /// while they still vote on a held one).
    chain: VecDeque<HeldContact>,
    /// Side of the last released contact: the final contact after it is the other foot's.
    last_side: Option<Side>,
    last_side_confidence: f64,
    fc_candidates: Vec<(f64, f64)>,
    bout: u64,
    event_index: u64,
    turn: Option<OpenTurn>,
    turn_index: u64,
    kernels: Kernels,
    scratch: Scratch,
    /// Hop boundaries lie at this time plus whole hops (see [`EventDetector::align_hops`]).
    grid_phase_s: f64,
    t0_ns: Option<u64>,
    /// Contacts after a held one that vote on its side (`side_vote_contacts`; 0 for the early
    /// contacts of [`crate::early`], whose vote looks only back).
    vote_ahead: usize,
    sides: SideCues,
    pub counters: DetectorCounters,
}

/// What an interval's analysis keeps for the next ones: the gate, the cached smoothing of the
/// vertical acceleration (at the current step period's σ) and reused buffers.
#[derive(Debug, Default)]
struct Scratch {
    gate: Gate,
    smooth_cache: Smoothed,
    smooth2_cache: Smoothed,
    smooth: Vec<f64>,
    rise: Vec<f64>,
    smooth2: Vec<f64>,
    descent: Vec<f64>,
}

impl EventDetector {
    pub fn new(p: DetectorParams) -> Self {
        EventDetector {
            p,
            window: Window::default(),
            fs: None,
            t0: None,
            next_s: 0.0,
            last_ic: None,
            opening: Vec::new(),
            last_chained_s: None,
            chain: VecDeque::new(),
            last_side: None,
            last_side_confidence: 0.0,
            fc_candidates: Vec::new(),
            bout: 0,
            event_index: 0,
            turn: None,
            turn_index: 0,
            kernels: Kernels::default(),
            scratch: Scratch::default(),
            grid_phase_s: 0.0,
            t0_ns: None,
            vote_ahead: p.side_vote_contacts,
            sides: SideCues::default(),
            counters: DetectorCounters::default(),
        }
    }

    /// Puts the hop boundaries at whole hops of the stream's own clock (Unix time), `t0_ns`
    /// being the stamp of the sample at t = 0: a detector started later in the stream (a
    /// restarted node) then decides the same intervals as one that saw it from the start, and
    /// finds the same contacts. Without it the boundaries are whole hops from t = 0. Before the
    /// first sample only.
    pub fn align_hops(&mut self, t0_ns: u64) {
        let hop_ns = (self.p.hop_s * 1e9).round() as u64;
        if hop_ns > 0 && self.t0.is_none() {
            self.grid_phase_s = -((t0_ns % hop_ns) as f64) * 1e-9;
            self.t0_ns = Some(t0_ns);
        }
    }

    /// Where the gate's blocks start: on the stream's clock, as the hops (whole multiples of
    /// both a block and a hop from a Unix time that is a whole number of them), so that a
    /// restarted node's blocks are its first run's; from t = 0 without [`Self::align_hops`].
    fn block_phase_s(&self, fs: f64) -> f64 {
        let Some(t0_ns) = self.t0_ns else { return 0.0 };
        let m = Gate::block_size(fs) as u64;
        let per_hop = ((self.p.hop_s * fs).round() as u64).max(1);
        let (mut a, mut b) = (m, per_hop);
        while b != 0 {
            (a, b) = (b, a % b);
        }
        let period_ns = ((m / a * per_hop) as f64 / fs * 1e9).round() as u64;
        if period_ns == 0 {
            return 0.0;
        }
        -((t0_ns % period_ns) as f64) * 1e-9
    }

    /// The hop boundary at or before `t`.
    fn hop_floor(&self, t: f64) -> f64 {
        let phase = self.grid_phase_s;
        phase + ((t - phase) / self.p.hop_s).floor() * self.p.hop_s
    }

    /// Sides voted only by the contacts before each one (and its own evidence), and a bout's
    /// first contact not held for the ones after it, so that a contact is published as soon as
    /// it is found.
    pub(crate) fn voting_back_only(mut self) -> Self {
        self.vote_ahead = 0;
        self.p.initiation_ratio = 0.0;
        self
    }

    /// The input is in body axes (x forward, y left, z up): the sway towards the right foot
    /// is then along −y, known rather than learned. Before the first sample only.
    pub fn use_body_axes(&mut self) {
        if self.t0.is_none() {
            self.sides.use_body_axes();
        }
    }

    pub fn params(&self) -> &DetectorParams {
        &self.p
    }

    /// How the session's sign of the sides (which way is right) stands so far.
    pub fn side_sign(&self) -> SideSign {
        self.sides.sign()
    }

    pub fn push(&mut self, s: MotionSample) -> Vec<Detection> {
        let mut out = Vec::new();
        self.push_into(s, &mut out);
        out
    }

    /// [`push`](Self::push) appending to `out`: no allocation per sample.
    pub fn push_into(&mut self, s: MotionSample, out: &mut Vec<Detection>) {
        let last = self.window.last();
        if !(s.t_s.is_finite()
            && s.vertical_acc_mps2.is_finite()
            && s.yaw_rate_radps.is_finite()
            && s.horizontal_acc_mps2.iter().all(|v| v.is_finite())
            && s.up_in_sensor.iter().all(|v| v.is_finite()))
            || last.is_some_and(|(t, ..)| s.t_s <= t)
        {
            self.counters.skipped_non_finite += 1;
            return;
        }
        self.counters.samples += 1;
        if self.t0.is_none() {
            self.t0 = Some(s.t_s);
            self.next_s = self.hop_floor(s.t_s);
        }
        // A long gap is cut also before the rate is known: otherwise the hops over it (a time
        // stamp years ahead) would take minutes.
        if let Some((lt, lav, lyaw, lh)) = last {
            let gap = s.t_s - lt;
            let missing = self.fs.map_or(0, |fs| (gap * fs).round() as u64);
            if gap > self.p.max_gap_s {
                // Nothing to see across it: what came before is decided with the samples there
                // are, and the stream starts again here.
                self.counters.long_gaps += 1;
                self.finish_into(out);
                self.window.clear();
                self.scratch.gate.clear();
                self.scratch.smooth_cache.clear();
                self.scratch.smooth2_cache.clear();
                self.fc_candidates.clear();
                self.next_s = self.hop_floor(s.t_s);
            } else if missing >= 2 {
                self.counters.interpolated_samples += missing - 1;
                for k in 1..missing {
                    let w = k as f64 / missing as f64;
                    let lerp = |a: f64, b: f64| a + w * (b - a);
                    let h = s.horizontal_acc_mps2;
                    self.add(
                        lerp(lt, s.t_s),
                        lerp(lav, s.vertical_acc_mps2),
                        lerp(lyaw, s.yaw_rate_radps),
                        [lerp(lh[0], h[0]), lerp(lh[1], h[1]), lerp(lh[2], h[2])],
                        s.up_in_sensor,
                    );
                }
            }
        }
        self.add(
            s.t_s,
            s.vertical_acc_mps2,
            s.yaw_rate_radps,
            s.horizontal_acc_mps2,
            s.up_in_sensor,
        );
        if self.fs.is_none() {
            if self.window.len() < 16 {
                return;
            }
            self.set_rate(1.0 / self.window.median_interval());
        }
        while s.t_s >= self.next_s + self.p.hop_s + self.p.lookahead_s {
            let (a, b) = (self.next_s, self.next_s + self.p.hop_s);
            self.decide(a, b, s.t_s, out);
            self.next_s = b;
        }
    }

    /// Ends the input: decides the remaining intervals with the samples there are.
    pub fn finish(&mut self) -> Vec<Detection> {
        let mut out = Vec::new();
        self.finish_into(&mut out);
        out
    }

    fn finish_into(&mut self, out: &mut Vec<Detection>) {
        let Some((last, ..)) = self.window.last() else {
            self.open_bout(true, self.next_s, out);
            self.release(true, self.next_s, out);
            return;
        };
        if self.fs.is_none() && self.window.len() >= 3 {
            let n = self.window.len() as f64 - 1.0;
            let first = self.window.first_t().unwrap_or(last);
            self.set_rate(n / (last - first));
        }
        if self.fs.is_none() {
            return;
        }
        while self.next_s <= last {
            let (a, b) = (self.next_s, self.next_s + self.p.hop_s);
            self.decide(a, b, last, out);
            self.next_s = b;
        }
        self.open_bout(true, last, out);
        self.release(true, last, out);
        if let Some(turn) = self.turn.take() {
            self.close_turn(turn, out);
        }
    }

    fn decide(&mut self, a: f64, b: f64, now: f64, out: &mut Vec<Detection>) {
        let p = self.p;
        let Some(fs) = self.fs else { return };
        // Keep what the analysis of [a, b) can reach: frame, kernels and prominence windows.
        self.window
            .drop_before(a - (p.frame_s / 2.0 + 2.0 * p.max_step_s));
        self.counters.hops += 1;
        // No contact decided from here on can join the bout: its opening is decided with the
        // contacts there are.
        if !self.opening.is_empty()
            && self
                .last_ic
                .is_some_and(|l| a - p.onset_window_s > l.t_s + p.max_break_s)
        {
            self.open_bout(true, now, out);
        }
        // No contact decided from here on can join the chain (contacts lie at most the onset
        // window before their interval): its held contacts are voted on with the ones there are.
        if self
            .last_ic
            .is_some_and(|l| a - p.onset_window_s > l.t_s + p.side_chain_steps * l.step_period_s)
        {
            self.release(true, now, out);
        }
        // The window's arrays are read in place; taken out for the interval so that the
        // detector's state can change meanwhile.
        let window = std::mem::take(&mut self.window);
        let mut scratch = std::mem::take(&mut self.scratch);
        self.analyse(&window, &mut scratch, a, b, now, fs, out);
        self.window = window;
        self.scratch = scratch;
    }

    /// The step period walking goes on at through a turn whose irregular steps break the
    /// frame's periodicity (a U-turn's), for the interval from `a` with the sensor's vertical
    /// now `up`: the last contact's, if the pelvis is turning, upright as then, and the last
    /// contact lies within `turn_continuation_steps` of its step periods before `a` in a
    /// walking bout.
    fn walking_through_turn(&self, a: f64, up: [f64; 3]) -> Option<f64> {
        let p = &self.p;
        let last = self.last_ic?;
        let turning = self.turn.is_some_and(|o| o.peak_dps >= p.turn_min_peak_dps);
        let cos_tilt: f64 = (0..3).map(|k| up[k] * last.up[k]).sum();
        (turning
            && cos_tilt >= p.turn_max_tilt_deg.to_radians().cos()
            && last.bout_contacts >= p.turn_min_bout_contacts
            && a - last.t_s <= p.turn_continuation_steps * last.step_period_s)
            .then_some(last.step_period_s)
    }

    /// One sample into the window and the gate (which starts once the rate is known).
    fn add(&mut self, t: f64, av: f64, yaw: f64, horizontal: [f64; 3], up: [f64; 3]) {
        self.window
            .push(t, av, yaw, horizontal, up, self.p.sway_leak_s);
        if self.fs.is_some() {
            self.scratch.gate.push(t, av, yaw);
        }
    }

    /// The sampling rate, known from the first samples; the gate takes them all.
    fn set_rate(&mut self, fs: f64) {
        self.fs = Some(fs);
        let phase = self.block_phase_s(fs);
        let gate = &mut self.scratch.gate;
        gate.set_rate(fs, phase);
        let (t, av, yaw) = (self.window.t(), self.window.av(), self.window.yaw());
        for i in 0..t.len() {
            gate.push(t[i], av[i], yaw[i]);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn analyse(
        &mut self,
        window: &Window,
        sc: &mut Scratch,
        a: f64,
        b: f64,
        now: f64,
        fs: f64,
        out: &mut Vec<Detection>,
    ) {
        let p = self.p;
        let (t, av, yaw) = (window.t(), window.av(), window.yaw());
        let abs0 = window.first_abs();
        let index = |time: f64| t.partition_point(|&x| x < time);
        let (ia, ib) = (index(a), index(b));
        sc.gate.drop_before(t.first().copied().unwrap_or(a));

        let (turn_t, turn_rate) =
            sc.gate
                .smoothed_yaw(&mut self.kernels, fs, p.turn_smoothing_s, a, b);
        let rates: Vec<f64> = (ia..ib.min(t.len()))
            .map(|i| gate::interpolate(turn_t, turn_rate, t[i]))
            .collect();
        self.turns(t, &rates, fs, ia, ib, out);

        // Walking and step period over the frame centred on the interval, in the gate's
        // walking band (~0.5–3 Hz, Iluz et al. 2014) as a difference of Gaussians.
        let centre = (a + b) / 2.0;
        let (frame_from, frame_to) = (centre - p.frame_s / 2.0, centre + p.frame_s / 2.0);
        let gate_rate = sc.gate.rate(fs);
        let band = sc.gate.band(
            &mut self.kernels,
            fs,
            p.band_low_s,
            p.band_trend_s,
            frame_from,
            frame_to,
        );
        let activity = signal::std(band);
        // The autocorrelation is the costly part: a frame too still to be walking needs none.
        if activity < p.min_activity_mps2 {
            return;
        }
        let period = gate::step_period(band, gate_rate, p.min_step_s, p.max_step_s);
        let periodic = period.filter(|&(_, r)| r >= p.min_periodicity);
        let step_period_s = match periodic {
            Some((s, _)) => s,
            None => {
                let Some(s) = self.walking_through_turn(a, window.last_up()) else {
                    return;
                };
                self.counters.walking_through_turn_hops += 1;
                s
            }
        };
        self.counters.walking_hops += 1;
        // σ from the step period in whole samples, so that steady walking keeps one σ (and
        // its cached smoothing) from interval to interval.
        let sigma = ((p.smoothing_fraction * step_period_s)
            .clamp(p.min_smoothing_s, p.max_smoothing_s)
            * fs
            * 2.0)
            .round()
            .max(1.0)
            / 2.0;
        let kernel = self.kernels.get(sigma);
        let h = kernel.half;
        let step = (step_period_s * fs).round() as usize;
        let (fa, fb) = (index(frame_from), index(frame_to));
        // The smoothing over the frame (for the prominence) and whatever [a, b)'s contacts
        // reach; the arrays below are indexed from `lo`.
        let lo = fa.min(ia.saturating_sub(step + 2 * h + 3));
        let hi = fb.max(ib + step + 2 * h + 3).min(av.len());
        sc.smooth_cache
            .values(av, abs0, &kernel, abs0 + lo, abs0 + hi, &mut sc.smooth);
        signal::derivative_into(&sc.smooth, &mut sc.rise);
        sc.smooth2_cache.values(
            &sc.smooth,
            abs0 + lo,
            &kernel,
            abs0 + lo,
            abs0 + hi,
            &mut sc.smooth2,
        );
        signal::derivative_into(&sc.smooth2, &mut sc.descent);
        let prominence = p.prominence_fraction * signal::std(&sc.smooth[fa - lo..fb - lo]);
        let (smooth, rise, descent) = (&sc.smooth, &sc.rise, &sc.descent);
        let n = smooth.len();
        // A step is the largest peak within ± half a step: two peaks closer than that cannot both be steps.
        let near = (0.5 * step_period_s * fs).round().max(1.0) as usize;

        // Band-passed yaw rate, only where a contact needs it.
        let (side_kernel, side_trend) = (
            self.kernels.get(p.side_smoothing_s * fs),
            self.kernels.get(p.side_trend_s * fs),
        );
        let side_at = |j: usize| {
            signal::smooth_at(yaw, &side_kernel, j) - signal::smooth_at(yaw, &side_trend, j)
        };

        // The impact's own onset, at a σ of its own (a smaller share of the step).
        let impact = (p.impact_smoothing_fraction > 0.0).then(|| {
            self.kernels.get(
                ((p.impact_smoothing_fraction * step_period_s * fs * 2.0).round() / 2.0).max(0.5),
            )
        });

        // Final-contact candidates: steepest descents, kept until the next contact.
        let fc_near = (0.25 * step_period_s * fs).round().max(1.0) as usize;
        for i in (ia - lo)..(ib - lo).min(n) {
            let l = i.saturating_sub(fc_near);
            let h = (i + fc_near + 1).min(n);
            if descent[l..h].iter().all(|&v| descent[i] <= v) && descent[i] < 0.0 {
                self.fc_candidates.push((t[lo + i], -descent[i]));
            }
        }
        for i in (ia - lo)..(ib - lo).min(n) {
            let l = i.saturating_sub(near);
            let h = (i + near + 1).min(n);
            if !smooth[l..h].iter().all(|&v| smooth[i] >= v) {
                continue;
            }
            let before = smooth[i.saturating_sub(step)..=i]
                .iter()
                .copied()
                .fold(f64::MAX, f64::min);
            let after = smooth[i..(i + step + 1).min(n)]
                .iter()
                .copied()
                .fold(f64::MAX, f64::min);
            let height = (smooth[i] - before).min(smooth[i] - after);
            if height < prominence {
                continue;
            }
            // The contact itself is the onset of the impact: the steepest rise (peak jerk) in
            // the rise to the peak.
            let onset_from = i.saturating_sub((p.onset_window_s * fs).round() as usize);
            let j = lo
                + (onset_from..=i)
                    .max_by(|&x, &y| rise[x].total_cmp(&rise[y]))
                    .unwrap_or(i);
            // Each interval smooths with its own step period, so a peak at an interval's edge can
            // be found again by the next one, or a shuffle's half-step pass: no step is shorter
            // than the shortest step period.
            if self
                .last_ic
                .is_some_and(|last| t[j] <= last.t_s + p.min_step_s)
            {
                self.counters.too_close_contacts += 1;
                continue;
            }
            // Through a turn a smaller peak is the trunk's sway, not a step.
            if periodic.is_none()
                && self
                    .last_ic
                    .is_some_and(|last| height < p.turn_impact_ratio * last.prominence)
            {
                continue;
            }
            // The pelvis's yaw oscillation reverses each step: against the same band one step
            // before and after, what is left of a turn (slower than a stride) cancels.
            let band = against_neighbours(yaw, j, step, side_at);
            // The trunk sways over the foot that lands: its velocity at the contact points to
            // that foot (the same band, and against the steps before and after).
            let sway = [0, 1, 2].map(|k| {
                let v = window.sway(k);
                against_neighbours(v, j, step, |i| {
                    signal::smooth_at(v, &side_kernel, i) - signal::smooth_at(v, &side_trend, i)
                })
            });
            let cues = SideEvidence {
                yaw_band: band,
                sway,
                // The step before the contact: the pendulum's exchange over it.
                pendulum: window.pendulum_between(j.saturating_sub(step), j),
                up: window.last_up(),
            };
            let impact_s = match (&impact, periodic) {
                (Some(k), Some((_, r))) if r >= p.impact_min_periodicity => {
                    // Not before the onset window: a contact is published within the
                    // detector's stated latency of it (hop + look-ahead + onset window).
                    let from = j
                        .saturating_sub(
                            (p.impact_before_fraction * step_period_s * fs).round() as usize
                        )
                        .max(lo + onset_from);
                    let to = j + (p.impact_after_fraction * step_period_s * fs).round() as usize;
                    t[impact_onset(av, k, from, to).unwrap_or(j)]
                }
                _ => t[j],
            };
            self.initial_contact(t[j], impact_s, cues, step_period_s, height, now, out);
        }
    }
}

/// The steepest rise of `x` smoothed with `k` at an index in `from..=to` (clipped to where a
/// central difference exists), or `None` where there is none.
fn impact_onset(x: &[f64], k: &signal::Kernel, from: usize, to: usize) -> Option<usize> {
    let (from, to) = (from.max(1), to.min(x.len().saturating_sub(2)));
    let rise = |i: usize| signal::smooth_at(x, k, i + 1) - signal::smooth_at(x, k, i - 1);
    (from..=to)
        .map(|i| (i, rise(i)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// `band(j)` less the mean of `band` one step before and after `j` (those within `x`).
fn against_neighbours(x: &[f64], j: usize, step: usize, band: impl Fn(usize) -> f64) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for k in [j.checked_sub(step), Some(j + step)].into_iter().flatten() {
        if k < x.len() {
            sum += band(k);
            count += 1;
        }
    }
    let own = band(j);
    if count > 0 {
        own - sum / count as f64
    } else {
        own
    }
}

impl gait_model::Operator for EventDetector {
    type Input = MotionSample;
    type Output = Detection;

    fn push(&mut self, sample: MotionSample, out: &mut Vec<Detection>) {
        self.push_into(sample, out);
    }

    fn finish(&mut self, out: &mut Vec<Detection>) {
        self.finish_into(out);
    }
}

/// A synthetic walk at `step` s per step, in body axes: a vertical bounce (contacts where it
/// rises fastest, t = k·step), the pelvis's yaw oscillation at the stride period (+20 °/s at
/// right contacts, k even, −20 °/s at left ones) and the trunk's sway (0.1 m/s towards the
/// foot that lands, right = −y).
#[cfg(test)]
pub(crate) fn walking_sample(t: f64, step: f64) -> MotionSample {
    let pi = std::f64::consts::PI;
    MotionSample {
        t_s: t,
        vertical_acc_mps2: 1.5 * (2.0 * pi * t / step).sin(),
        yaw_rate_radps: 20f64.to_radians() * (pi * t / step).cos(),
        horizontal_acc_mps2: [0.0, 0.1 * pi / step * (pi * t / step).sin(), 0.0],
        up_in_sensor: [0.0, 0.0, 1.0],
    }
}

#[cfg(test)]
mod tests;
