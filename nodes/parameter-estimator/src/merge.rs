//! The estimator reads two streams that reach it by different paths: the samples straight from
//! the orientation filter, the events through the event detector, which decides each one seconds
//! of samples after it. Live at real time the samples lead by those seconds; a replay at full
//! speed lets either path run minutes ahead (every queue on the way fills), and the estimator's
//! core, which keeps the last minute of samples and closes a bout 30 s of samples after its last
//! event, would then measure the events on the wrong samples or drop them as late. So the samples
//! are held until the detector has read them (its progress messages, each applied once the
//! events it follows are here, and each event's own decision time), and each event until the
//! samples it was decided on have arrived: the core sees the two streams in the order
//! `gait analyze` gives them, however fast they come. Sans-IO.
use std::collections::VecDeque;

use gait_model::GaitEvent;
use gait_parameters::estimator::{EstimatorInput, PelvisSample};

/// The most samples held for a detector that says nothing (none running, or a recording made
/// before the progress stream): more than the queues on the way hold (a subscriber's inbox,
/// the runner's channel), so that a detector behind a full queue is waited for; beyond it the
/// samples go on, counted.
pub const MAX_HELD_SAMPLES: usize = 4 * gait_runtime::bus::INBOX_CAPACITY;
/// The most events held waiting for their samples (an orientation stream that stopped), and
/// progress messages waiting for their events (lost ones).
pub const MAX_HELD_EVENTS: usize = 1024;

#[derive(Debug, Default)]
pub struct TimeMerge {
    samples: VecDeque<PelvisSample>,
    /// Events with the time they were decided at (s, the core's clock).
    events: VecDeque<(GaitEvent, f64)>,
    /// The detector has read its input up to here.
    progress_s: f64,
    /// Progress not yet applied: (time, the events it follows).
    pending_progress: VecDeque<(f64, u64)>,
    /// One past the highest event number received.
    events_next: u64,
    /// The newest sample received.
    latest_s: f64,
    /// Samples and events given on by the limits above rather than in order.
    pub released_unmerged: u64,
}

impl TimeMerge {
    pub fn new() -> Self {
        TimeMerge {
            progress_s: f64::NEG_INFINITY,
            latest_s: f64::NEG_INFINITY,
            ..Default::default()
        }
    }

    /// Samples waiting for the detector.
    pub fn held(&self) -> usize {
        self.samples.len()
    }

    pub fn sample(&mut self, s: PelvisSample, out: &mut Vec<EstimatorInput>) {
        if s.t_s.is_finite() {
            self.latest_s = self.latest_s.max(s.t_s);
        }
        self.samples.push_back(s);
        self.drain(out);
    }

    /// An event (number `seq` on its stream), decided when the detector had read up to
    /// `decided_at_s`.
    pub fn event(
        &mut self,
        e: GaitEvent,
        decided_at_s: f64,
        seq: u64,
        out: &mut Vec<EstimatorInput>,
    ) {
        if seq.saturating_add(1) < self.events_next {
            // The numbers went back: a restarted detector, whose progress counts afresh.
            self.pending_progress.clear();
            self.events_next = 0;
        }
        self.events_next = self.events_next.max(seq.saturating_add(1));
        let decided = if decided_at_s.is_finite() {
            decided_at_s.max(e.t_s)
        } else {
            e.t_s
        };
        self.events.push_back((e, decided));
        self.drain(out);
    }

    /// The detector has read its input up to `t_s`, after publishing `events_before` events.
    pub fn progress(&mut self, t_s: f64, events_before: u64, out: &mut Vec<EstimatorInput>) {
        if self
            .pending_progress
            .back()
            .is_some_and(|&(_, before)| events_before < before)
        {
            // Counted from 0 again: a restarted detector.
            self.pending_progress.clear();
            self.events_next = 0;
        }
        if t_s.is_finite() {
            self.pending_progress.push_back((t_s, events_before));
        }
        self.drain(out);
    }

    /// The end of the input: everything held, in order.
    pub fn finish(&mut self, out: &mut Vec<EstimatorInput>) {
        while let Some((e, decided)) = self.events.pop_front() {
            self.release_samples_to(decided, out);
            out.push(EstimatorInput::Event(e));
        }
        out.extend(self.samples.drain(..).map(EstimatorInput::Sample));
    }

    fn release_samples_to(&mut self, t_s: f64, out: &mut Vec<EstimatorInput>) {
        while let Some(s) = self.samples.front()
            && (s.t_s <= t_s || s.t_s.is_nan())
        {
            out.extend(self.samples.pop_front().map(EstimatorInput::Sample));
        }
    }

    fn drain(&mut self, out: &mut Vec<EstimatorInput>) {
        // A progress counts once the events before it are here (they may come after it).
        while let Some(&(t_s, before)) = self.pending_progress.front() {
            if before > self.events_next && self.pending_progress.len() <= MAX_HELD_EVENTS {
                break;
            }
            if before > self.events_next {
                self.released_unmerged += 1;
            }
            self.pending_progress.pop_front();
            self.progress_s = self.progress_s.max(t_s);
        }
        // An event goes once the samples it was decided on are here, after them.
        while let Some(&(e, decided)) = self.events.front() {
            if decided > self.latest_s && self.events.len() <= MAX_HELD_EVENTS {
                break;
            }
            if decided > self.latest_s {
                self.released_unmerged += 1;
            }
            self.events.pop_front();
            self.progress_s = self.progress_s.max(decided);
            self.release_samples_to(decided, out);
            out.push(EstimatorInput::Event(e));
        }
        // What the detector has read can no longer be before one of its events' samples.
        self.release_samples_to(self.progress_s, out);
        while self.samples.len() > MAX_HELD_SAMPLES {
            self.released_unmerged += 1;
            out.extend(self.samples.pop_front().map(EstimatorInput::Sample));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gait_model::{EventKind, Side};

    fn sample(t_s: f64) -> PelvisSample {
        PelvisSample {
            t_s,
            vertical_acc_mps2: 0.0,
            yaw_rate_radps: 0.0,
            angles_deg: [0.0; 3],
            up_in_sensor: [0.0, 0.0, 1.0],
        }
    }

    fn event(t_s: f64) -> GaitEvent {
        GaitEvent {
            t_s,
            boundary_s: t_s,
            kind: EventKind::InitialContact,
            side: Side::Left,
            bout: 0,
            index: 1,
            step_period_s: 0.0,
            decided_at_s: 0.0,
            side_confidence: 1.0,
        }
    }

    /// The times given on, events marked by a negative sign.
    fn times(out: &[EstimatorInput]) -> Vec<f64> {
        out.iter()
            .map(|i| match i {
                EstimatorInput::Sample(s) => s.t_s,
                EstimatorInput::Event(e) => -e.t_s,
            })
            .collect()
    }

    #[test]
    fn samples_wait_for_the_detector_to_have_read_them() {
        let mut m = TimeMerge::new();
        let mut out = Vec::new();
        for t in 1..=5 {
            m.sample(sample(t as f64), &mut out);
        }
        assert!(out.is_empty(), "{:?}", times(&out));
        m.progress(2.0, 0, &mut out);
        assert_eq!(times(&out), [1.0, 2.0]);
        assert_eq!(m.held(), 3);
    }

    #[test]
    fn a_progress_waits_for_the_events_before_it() {
        let mut m = TimeMerge::new();
        let mut out = Vec::new();
        for t in 1..=9 {
            m.sample(sample(t as f64), &mut out);
        }
        // Read up to 8 s after two events; the second (decided at 6 s) is not here yet.
        m.event(event(2.0), 3.0, 0, &mut out);
        m.progress(8.0, 2, &mut out);
        assert_eq!(times(&out), [1.0, 2.0, 3.0, -2.0]);
        m.event(event(5.0), 6.0, 1, &mut out);
        assert_eq!(times(&out)[4..], [4.0, 5.0, 6.0, -5.0, 7.0, 8.0]);
        // A restarted detector counts from 0 again.
        m.progress(8.5, 0, &mut out);
        m.sample(sample(10.0), &mut out);
        m.event(event(9.5), 10.0, 0, &mut out);
        assert_eq!(times(&out)[10..], [9.0, 10.0, -9.5]);
        assert_eq!(m.released_unmerged, 0);
    }

    #[test]
    fn an_event_goes_after_the_samples_it_was_decided_on() {
        let mut m = TimeMerge::new();
        let mut out = Vec::new();
        // The event path ahead: the event decided at 4 s comes before the samples reach 4 s.
        m.sample(sample(1.0), &mut out);
        m.event(event(2.0), 4.0, 0, &mut out);
        for t in 2..=5 {
            m.sample(sample(t as f64), &mut out);
        }
        assert_eq!(times(&out), [1.0, 2.0, 3.0, 4.0, -2.0]);
        // The sample path ahead: samples wait, the event goes at once after them.
        m.event(event(4.5), 5.0, 1, &mut out);
        assert_eq!(times(&out)[5..], [5.0, -4.5]);
        assert_eq!(m.released_unmerged, 0);
    }

    #[test]
    fn a_silent_detector_holds_a_bounded_number_of_samples() {
        let mut m = TimeMerge::new();
        let mut out = Vec::new();
        for i in 0..MAX_HELD_SAMPLES + 10 {
            m.sample(sample(i as f64 * 0.01), &mut out);
        }
        assert_eq!(out.len(), 10);
        assert_eq!(m.held(), MAX_HELD_SAMPLES);
        assert_eq!(m.released_unmerged, 10);
        m.finish(&mut out);
        assert_eq!(out.len(), MAX_HELD_SAMPLES + 10);
        let t = times(&out);
        assert!(t.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn finish_gives_everything_in_order() {
        let mut m = TimeMerge::new();
        let mut out = Vec::new();
        m.sample(sample(1.0), &mut out);
        m.sample(sample(2.0), &mut out);
        m.event(event(1.5), 3.0, 0, &mut out);
        m.sample(sample(2.5), &mut out);
        assert!(out.is_empty());
        m.finish(&mut out);
        assert_eq!(times(&out), [1.0, 2.0, 2.5, -1.5]);
    }
}
