//! The event-detector core: walking detection, initial and final contacts, left/right and turns
//! from the pelvis's earth-frame vertical acceleration and yaw rate. Sans-IO and streaming: it
//! decides the events of each 0.5 s interval once 2 s of samples after it have arrived (the
//! look-ahead, the hop and up to 0.25 s from the impact's onset to its peak: 2.0–2.75 s), then
//! holds a contact until the two after it are known, whose sides vote on its side; a live
//! contact is published 2.0–6.85 s after it happened (mobgap-lab: median 3.6 s, 99th percentile
//! 5.3 s), and the offline run (the same core fed the whole record) gives the same events.
//!
//! Method (McCamley et al. 2012, with its parameters in seconds and adapted to the cadence as
//! Caramia et al. 2019 propose): the vertical acceleration is smoothed with a Gaussian of σ = 10 %
//! of the current step period (McCamley's gaus1 CWT of the integrated signal is this smoothing;
//! the thesis's scale 70 at 238 Hz is σ = 0.21 s, 38 % of a 0.55 s step); its maxima (the upward
//! acceleration peak of the heel strike) locate the steps, and the initial contact is the onset of
//! that impact, the steepest rise in the 0.25 s before the peak (the peak itself lags the
//! reference contacts by ~50 ms on mobgap-lab; the onset by −33 ms). Final contacts are the
//! steepest descent (minimum of the derivative of the signal smoothed once more) between two
//! contacts. The step
//! period comes from the autocorrelation over 3 s; contacts are kept only where that window is
//! walking (periodic and active). The side is the sign of the band-passed yaw rate at the contact
//! (McCamley's method: right when > 0) less the mean of the same band one step before and one
//! after: the pelvis's yaw oscillation reverses each step, a turn's residue does not, so in turns
//! the sign holds (mobgap-lab L/R accuracy 0.82 → 0.87 against INDIP, 0.85 → 0.90 Stereophoto).
//! Feet alternate, so that value is one vote among the contact's and its two neighbours' on
//! either side (the other parity's values counting for the other side, each weighted by its
//! size), not across a pause longer than 1.5 step periods, which may hide a missed contact:
//! a jolt of the pelvis at one contact is outvoted (L/R 0.87 → 0.94 INDIP, 0.90 → 0.94
//! Stereophoto).
use std::collections::VecDeque;

use gait_model::{EventKind, GaitEvent, Side, Turn};

use crate::signal;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionSample {
    pub t_s: f64,
    /// Earth-frame vertical acceleration without gravity, up positive, m/s².
    pub vertical_acc_mps2: f64,
    /// Angular velocity about the earth's vertical, rad/s (positive = turning left).
    pub yaw_rate_radps: f64,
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
    /// A longer pause than this between contacts ends the walking bout.
    pub max_break_s: f64,
    /// Samples lost in a gap up to this long (a radio drop-out) are filled by linear
    /// interpolation, since the windows count samples; a longer gap ends the stream's segment.
    pub max_gap_s: f64,
    /// Band-pass of the yaw rate for the side: Gaussian σ of the smoothing and of the trend.
    pub side_smoothing_s: f64,
    pub side_trend_s: f64,
    /// The side of a contact is voted on by its own yaw-rate evidence and that of this many
    /// contacts before and after it (those of the other parity counting for the other side):
    /// feet alternate, so one contact's disturbed yaw rate is outvoted. 0: each contact alone.
    pub side_vote_contacts: usize,
    /// Contacts further apart than this many step periods are not voted across: a contact may
    /// have been missed between them, and the alternation would then carry the wrong parity.
    pub side_chain_steps: f64,
    /// Turns (El-Gohary et al. 2014, as in mobgap's TdElGohary).
    pub turn_smoothing_s: f64,
    pub turn_min_peak_dps: f64,
    pub turn_bound_dps: f64,
    pub turn_min_s: f64,
    pub turn_max_s: f64,
    pub turn_min_angle_deg: f64,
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
            max_break_s: 3.0,
            max_gap_s: 1.0,
            side_smoothing_s: 0.1,
            side_trend_s: 1.0,
            side_vote_contacts: 2,
            side_chain_steps: 1.5,
            turn_smoothing_s: 0.3,
            turn_min_peak_dps: 15.0,
            turn_bound_dps: 5.0,
            turn_min_s: 0.5,
            turn_max_s: 10.0,
            turn_min_angle_deg: 45.0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct LastContact {
    t_s: f64,
    step_period_s: f64,
}

/// A contact waiting for the contacts after it to vote on its side (with the final contact
/// before it, whose side follows from the previous contact's).
#[derive(Debug, Clone, Copy)]
struct HeldContact {
    ic: GaitEvent,
    fc: Option<GaitEvent>,
    /// The contact's own evidence: the band-passed yaw rate, > 0 for right.
    yaw_band: f64,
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
}

pub struct EventDetector {
    p: DetectorParams,
    buffer: VecDeque<MotionSample>,
    fs: Option<f64>,
    t0: Option<f64>,
    /// Start of the next interval to decide.
    next_s: f64,
    last_ic: Option<LastContact>,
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
    pub counters: DetectorCounters,
}

impl EventDetector {
    pub fn new(p: DetectorParams) -> Self {
        EventDetector {
            p,
            buffer: VecDeque::new(),
            fs: None,
            t0: None,
            next_s: 0.0,
            last_ic: None,
            chain: VecDeque::new(),
            last_side: None,
            last_side_confidence: 0.0,
            fc_candidates: Vec::new(),
            bout: 0,
            event_index: 0,
            turn: None,
            turn_index: 0,
            counters: DetectorCounters::default(),
        }
    }

    pub fn params(&self) -> &DetectorParams {
        &self.p
    }

    pub fn push(&mut self, s: MotionSample) -> Vec<Detection> {
        if !(s.t_s.is_finite() && s.vertical_acc_mps2.is_finite() && s.yaw_rate_radps.is_finite())
            || self.buffer.back().is_some_and(|b| s.t_s <= b.t_s)
        {
            self.counters.skipped_non_finite += 1;
            return Vec::new();
        }
        self.counters.samples += 1;
        if self.t0.is_none() {
            self.t0 = Some(s.t_s);
            self.next_s = s.t_s;
        }
        let mut out = Vec::new();
        if let (Some(fs), Some(last)) = (self.fs, self.buffer.back().copied()) {
            let gap = s.t_s - last.t_s;
            let missing = (gap * fs).round() as u64;
            if gap > self.p.max_gap_s {
                // Nothing to see across it: what came before is decided with the samples there
                // are, and the stream starts again here.
                self.counters.long_gaps += 1;
                out.extend(self.finish());
                self.buffer.clear();
                self.fc_candidates.clear();
                self.next_s = s.t_s;
            } else if missing >= 2 {
                self.counters.interpolated_samples += missing - 1;
                for k in 1..missing {
                    let w = k as f64 / missing as f64;
                    let lerp = |a: f64, b: f64| a + w * (b - a);
                    self.buffer.push_back(MotionSample {
                        t_s: lerp(last.t_s, s.t_s),
                        vertical_acc_mps2: lerp(last.vertical_acc_mps2, s.vertical_acc_mps2),
                        yaw_rate_radps: lerp(last.yaw_rate_radps, s.yaw_rate_radps),
                    });
                }
            }
        }
        self.buffer.push_back(s);
        if self.fs.is_none() {
            if self.buffer.len() < 16 {
                return Vec::new();
            }
            let mut dts: Vec<f64> = self
                .buffer
                .iter()
                .zip(self.buffer.iter().skip(1))
                .map(|(a, b)| b.t_s - a.t_s)
                .collect();
            dts.sort_by(f64::total_cmp);
            self.fs = Some(1.0 / dts[dts.len() / 2]);
        }
        while s.t_s >= self.next_s + self.p.hop_s + self.p.lookahead_s {
            let (a, b) = (self.next_s, self.next_s + self.p.hop_s);
            self.decide(a, b, s.t_s, &mut out);
            self.next_s = b;
        }
        out
    }

    /// Ends the input: decides the remaining intervals with the samples there are.
    pub fn finish(&mut self) -> Vec<Detection> {
        let mut out = Vec::new();
        let Some(last) = self.buffer.back().map(|s| s.t_s) else {
            self.release(true, self.next_s, &mut out);
            return out;
        };
        if self.fs.is_none() && self.buffer.len() >= 3 {
            let n = self.buffer.len() as f64 - 1.0;
            self.fs = Some(n / (last - self.buffer[0].t_s));
        }
        if self.fs.is_none() {
            return out;
        }
        while self.next_s <= last {
            let (a, b) = (self.next_s, self.next_s + self.p.hop_s);
            self.decide(a, b, last, &mut out);
            self.next_s = b;
        }
        self.release(true, last, &mut out);
        if let Some(turn) = self.turn.take() {
            self.close_turn(turn, &mut out);
        }
        out
    }

    fn decide(&mut self, a: f64, b: f64, now: f64, out: &mut Vec<Detection>) {
        let p = self.p;
        let Some(fs) = self.fs else { return };
        // Keep what the analysis of [a, b) can reach: frame, kernels and prominence windows.
        let keep_from = a - (p.frame_s / 2.0 + 2.0 * p.max_step_s);
        while self.buffer.front().is_some_and(|s| s.t_s < keep_from) {
            self.buffer.pop_front();
        }
        self.counters.hops += 1;
        // No contact decided from here on can join the chain (contacts lie at most the onset
        // window before their interval): its held contacts are voted on with the ones there are.
        if self
            .last_ic
            .is_some_and(|l| a - p.onset_window_s > l.t_s + p.side_chain_steps * l.step_period_s)
        {
            self.release(true, now, out);
        }
        let buf: Vec<MotionSample> = self.buffer.iter().copied().collect();
        let t: Vec<f64> = buf.iter().map(|s| s.t_s).collect();
        let av: Vec<f64> = buf.iter().map(|s| s.vertical_acc_mps2).collect();
        let yaw: Vec<f64> = buf.iter().map(|s| s.yaw_rate_radps).collect();
        let index = |time: f64| t.partition_point(|&x| x < time);
        let (ia, ib) = (index(a), index(b));

        self.turns(&t, &yaw, fs, ia, ib, out);

        // Walking and step period over the frame centred on the interval.
        let centre = (a + b) / 2.0;
        let (fa, fb) = (
            index(centre - p.frame_s / 2.0),
            index(centre + p.frame_s / 2.0),
        );
        // Band-pass ~0.5–3 Hz (Iluz et al. 2014's walking band) as a difference of Gaussians.
        let band: Vec<f64> = {
            let lo = signal::gaussian(&av[fa..fb], p.band_low_s * fs);
            let trend = signal::gaussian(&av[fa..fb], p.band_trend_s * fs);
            lo.iter().zip(&trend).map(|(a, b)| a - b).collect()
        };
        let frame = &band[..];
        let lags = (p.min_step_s * fs).round() as usize..=(p.max_step_s * fs).round() as usize;
        let period = signal::dominant_period(frame, lags);
        let activity = signal::std(frame);
        let walking =
            period.is_some_and(|(_, r)| r >= p.min_periodicity) && activity >= p.min_activity_mps2;
        if !walking {
            return;
        }
        self.counters.walking_hops += 1;
        let step_period_s = period.map_or(0.55, |(lag, _)| lag as f64 / fs);
        let sigma =
            (p.smoothing_fraction * step_period_s).clamp(p.min_smoothing_s, p.max_smoothing_s) * fs;
        // Smoothing only over the part of the buffer that [a, b)'s contacts can reach.
        let reach = (2.0 * step_period_s * fs + 8.0 * sigma).ceil() as usize + 2;
        let (lo, hi) = (ia.saturating_sub(reach), (ib + reach).min(av.len()));
        let smooth_part = signal::gaussian(&av[lo..hi], sigma);
        let mut smooth = vec![f64::NAN; av.len()];
        smooth[lo..hi].copy_from_slice(&smooth_part);
        let mut rise = vec![f64::NAN; av.len()];
        rise[lo..hi].copy_from_slice(&signal::derivative(&smooth_part));
        let mut descent = vec![f64::NAN; av.len()];
        descent[lo..hi]
            .copy_from_slice(&signal::derivative(&signal::gaussian(&smooth_part, sigma)));
        let prominence = p.prominence_fraction * signal::std(&signal::gaussian(&av[fa..fb], sigma));
        let step = (step_period_s * fs).round() as usize;
        // A step is the largest peak within ± half a step: two peaks closer than that cannot both be steps.
        let near = (0.5 * step_period_s * fs).round().max(1.0) as usize;

        // Band-passed yaw rate, only where a contact needs it.
        let side_at = |j: usize| {
            signal::gaussian_at(&yaw, p.side_smoothing_s * fs, j)
                - signal::gaussian_at(&yaw, p.side_trend_s * fs, j)
        };

        // Final-contact candidates: steepest descents, kept until the next contact.
        let fc_near = (0.25 * step_period_s * fs).round().max(1.0) as usize;
        for i in ia..ib.min(descent.len()) {
            let lo = i.saturating_sub(fc_near);
            let hi = (i + fc_near + 1).min(descent.len());
            if descent[lo..hi].iter().all(|&v| descent[i] <= v) && descent[i] < 0.0 {
                self.fc_candidates.push((t[i], -descent[i]));
            }
        }
        for i in ia..ib.min(smooth.len()) {
            let lo = i.saturating_sub(near);
            let hi = (i + near + 1).min(smooth.len());
            if !smooth[lo..hi].iter().all(|&v| smooth[i] >= v) {
                continue;
            }
            let before = smooth[i.saturating_sub(step)..=i]
                .iter()
                .copied()
                .fold(f64::MAX, f64::min);
            let after = smooth[i..(i + step + 1).min(smooth.len())]
                .iter()
                .copied()
                .fold(f64::MAX, f64::min);
            if smooth[i] - before < prominence || smooth[i] - after < prominence {
                continue;
            }
            // The contact itself is the onset of the impact: the steepest rise (peak jerk) in
            // the rise to the peak.
            let onset_from = i.saturating_sub((p.onset_window_s * fs).round() as usize);
            let j = (onset_from..=i)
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
            // The pelvis's yaw oscillation reverses each step: against the same band one step
            // before and after, what is left of a turn (slower than a stride) cancels.
            let mut band = side_at(j);
            let neighbours: Vec<f64> = [j.checked_sub(step), Some(j + step)]
                .into_iter()
                .flatten()
                .filter(|&k| k < yaw.len())
                .map(side_at)
                .collect();
            if !neighbours.is_empty() {
                band -= neighbours.iter().sum::<f64>() / neighbours.len() as f64;
            }
            self.initial_contact(t[j], band, step_period_s, now, out);
        }
    }

    fn initial_contact(
        &mut self,
        t_s: f64,
        yaw_band: f64,
        step_period_s: f64,
        now: f64,
        out: &mut Vec<Detection>,
    ) {
        let mut fc = None;
        let same_chain = match self.last_ic {
            Some(last) if t_s - last.t_s <= self.p.max_break_s => {
                let best = self
                    .fc_candidates
                    .iter()
                    .filter(|(t, _)| *t > last.t_s && *t < t_s)
                    .copied()
                    .max_by(|x, y| x.1.total_cmp(&y.1));
                if let Some((t_fc, _)) = best {
                    self.event_index += 1;
                    self.counters.final_contacts += 1;
                    fc = Some(GaitEvent {
                        t_s: t_fc,
                        kind: EventKind::FinalContact,
                        side: Side::Unknown,
                        bout: self.bout,
                        index: self.event_index,
                        step_period_s,
                        decided_at_s: now,
                        side_confidence: 0.0,
                    });
                }
                t_s - last.t_s <= self.p.side_chain_steps * step_period_s
            }
            Some(_) => {
                self.bout += 1;
                false
            }
            None => false,
        };
        if !same_chain {
            self.release(true, now, out);
        }
        self.fc_candidates.retain(|(t, _)| *t > t_s);
        self.event_index += 1;
        self.counters.initial_contacts += 1;
        self.last_ic = Some(LastContact { t_s, step_period_s });
        self.chain.push_back(HeldContact {
            ic: GaitEvent {
                t_s,
                kind: EventKind::InitialContact,
                side: side_of(yaw_band),
                bout: self.bout,
                index: self.event_index,
                step_period_s,
                decided_at_s: now,
                side_confidence: 0.0,
            },
            fc,
            yaw_band,
            released: false,
        });
        self.release(false, now, out);
    }

    /// Publishes the held contacts whose vote is complete (all of them when the chain is
    /// `closed`), each after the final contact before it.
    fn release(&mut self, closed: bool, now: f64, out: &mut Vec<Detection>) {
        let k = self.p.side_vote_contacts;
        let n = self.chain.len();
        for i in 0..n {
            if self.chain[i].released {
                continue;
            }
            if !closed && i + k >= n {
                break;
            }
            // Contacts of the same parity vote for their side, the others for the opposite one,
            // each with the weight of its evidence.
            let (vote, weight) = (i.saturating_sub(k)..(i + k + 1).min(n))
                .map(|j| {
                    let b = self.chain[j].yaw_band;
                    if (i + j) % 2 == 0 { b } else { -b }
                })
                .fold((0.0, 0.0), |(v, w), b| (v + b, w + b.abs()));
            let h = &mut self.chain[i];
            h.released = true;
            let side = side_of(vote);
            let confidence = if side == Side::Unknown {
                0.0
            } else {
                0.5 + 0.5 * vote.abs() / weight
            };
            if side != h.ic.side {
                self.counters.sides_outvoted += 1;
            }
            if let Some(mut fc) = h.fc {
                // After a contact of one foot, the other foot leaves the ground.
                fc.side = self.last_side.map_or(Side::Unknown, Side::opposite);
                fc.side_confidence = if fc.side == Side::Unknown {
                    0.0
                } else {
                    self.last_side_confidence
                };
                fc.decided_at_s = now;
                out.push(Detection::Event(fc));
            }
            h.ic.side = side;
            h.ic.side_confidence = confidence;
            h.ic.decided_at_s = now;
            out.push(Detection::Event(h.ic));
            self.last_side = Some(side);
            self.last_side_confidence = confidence;
        }
        if closed {
            self.chain.clear();
        }
        // Released contacts vote only on the k after them.
        while self.chain.len() > k && self.chain.iter().take(k + 1).all(|h| h.released) {
            self.chain.pop_front();
        }
    }

    fn turns(
        &mut self,
        t: &[f64],
        yaw: &[f64],
        fs: f64,
        ia: usize,
        ib: usize,
        out: &mut Vec<Detection>,
    ) {
        let p = self.p;
        for i in ia..ib.min(yaw.len()) {
            let rate = signal::gaussian_at(yaw, p.turn_smoothing_s * fs, i);
            let rate_dps = rate.to_degrees();
            let dt = if i > 0 { t[i] - t[i - 1] } else { 1.0 / fs };
            if rate_dps.abs() > p.turn_bound_dps {
                let same_direction = self.turn.is_some_and(|o| {
                    o.angle_rad.signum() == rate_dps.signum() || o.angle_rad == 0.0
                });
                if !same_direction && let Some(o) = self.turn.take() {
                    self.close_turn(o, out);
                }
                let o = self.turn.get_or_insert(OpenTurn {
                    start_s: t[i],
                    last_s: t[i],
                    angle_rad: 0.0,
                    peak_dps: 0.0,
                });
                o.angle_rad += rate * dt;
                o.peak_dps = o.peak_dps.max(rate_dps.abs());
                o.last_s = t[i];
            } else if let Some(o) = self.turn.take() {
                self.close_turn(o, out);
            }
        }
    }

    fn close_turn(&mut self, o: OpenTurn, out: &mut Vec<Detection>) {
        let p = self.p;
        let duration = o.last_s - o.start_s;
        let angle = o.angle_rad.to_degrees();
        if o.peak_dps >= p.turn_min_peak_dps
            && (p.turn_min_s..=p.turn_max_s).contains(&duration)
            && angle.abs() >= p.turn_min_angle_deg
        {
            self.turn_index += 1;
            self.counters.turns += 1;
            out.push(Detection::Turn(Turn {
                index: self.turn_index,
                start_s: o.start_s,
                end_s: o.last_s,
                angle_deg: angle,
                peak_rate_dps: o.peak_dps,
            }));
        }
    }
}

impl gait_model::Operator for EventDetector {
    type Input = MotionSample;
    type Output = Detection;

    fn push(&mut self, sample: MotionSample, out: &mut Vec<Detection>) {
        out.extend(EventDetector::push(self, sample));
    }

    fn finish(&mut self, out: &mut Vec<Detection>) {
        out.extend(EventDetector::finish(self));
    }
}

#[cfg(test)]
mod tests;
