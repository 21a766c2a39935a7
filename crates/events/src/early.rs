//! Early contacts for a live display: each initial contact within a second of the foot strike,
//! its side provisional, then confirmed or revised by the final contact of [`EventDetector`].
//!
//! The final detector decides each 0.5 s of the stream 2 s later and holds a contact until the
//! two after it have voted on its side (2–7 s in all). The early one is the same method on a
//! short look-ahead: a 0.1-s hop decided 0.6 s later (a contact lies at most the 0.25-s onset
//! window before its peak, so it is out at most 0.1 + 0.6 + 0.25 s and one sample after it
//! happened), its side voted by the contacts before it only. What it cannot see yet — the
//! step after a peak, the rest of the walking frame — makes it miss or add a contact now and
//! then and get a side wrong; [`EarlyContacts::revise`] pairs each final contact with the early
//! one it confirms, and the early contacts no final one took are retracted.
use std::collections::VecDeque;

use gait_model::{EventKind, GaitEvent, Side};

use crate::detector::{Detection, DetectorParams, EventDetector, MotionSample};

/// An early contact and a final one are the same contact when this close (contacts are at
/// least `min_step_s` = 0.3 s apart).
pub const SAME_CONTACT_S: f64 = 0.15;

/// The early detector's parameters: the final detector's on a short look-ahead.
pub fn early_params(final_params: &DetectorParams) -> DetectorParams {
    DetectorParams {
        hop_s: 0.1,
        lookahead_s: 0.6,
        ..*final_params
    }
}

/// The early detector alone (its contacts as [`EarlyContacts`] publishes them).
pub fn detector(final_params: &DetectorParams) -> EventDetector {
    EventDetector::new(early_params(final_params)).voting_back_only()
}

#[derive(Debug, Default, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EarlyCounters {
    /// Early contacts published.
    pub published: u64,
    /// Early contacts a final contact confirmed, and those of them whose side it changed.
    pub confirmed: u64,
    pub sides_revised: u64,
    /// Early contacts no final contact took (an extra contact of the short look-ahead).
    pub retracted: u64,
    /// Final contacts that came without an early one.
    pub missed: u64,
}

/// What a final initial contact says about the early ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Revision {
    /// The early contact it confirms (its `index`), if any.
    pub confirms: Option<u64>,
    /// Whether that early contact's side was another one.
    pub side_changed: bool,
}

pub struct EarlyContacts {
    detector: EventDetector,
    /// Early contacts no final contact has reached yet, in time order.
    pending: VecDeque<GaitEvent>,
    detections: Vec<Detection>,
    pub counters: EarlyCounters,
}

impl EarlyContacts {
    pub fn new(final_params: &DetectorParams) -> Self {
        EarlyContacts {
            detector: detector(final_params),
            pending: VecDeque::new(),
            detections: Vec::new(),
            counters: EarlyCounters::default(),
        }
    }

    /// [`EventDetector::align_hops`] for the early detector.
    pub fn align_hops(&mut self, t0_ns: u64) {
        self.detector.align_hops(t0_ns);
    }

    /// [`EventDetector::use_body_axes`] for the early detector.
    pub fn use_body_axes(&mut self) {
        self.detector.use_body_axes();
    }

    /// One sample of the stream the final detector reads; appends the early contacts found.
    pub fn push(&mut self, s: MotionSample, out: &mut Vec<GaitEvent>) {
        let mut detections = std::mem::take(&mut self.detections);
        self.detector.push_into(s, &mut detections);
        self.keep(&mut detections, out);
        self.detections = detections;
    }

    /// The end of the stream: the early contacts of its last second.
    pub fn finish(&mut self, out: &mut Vec<GaitEvent>) {
        let mut detections = self.detector.finish();
        self.keep(&mut detections, out);
    }

    fn keep(&mut self, detections: &mut Vec<Detection>, out: &mut Vec<GaitEvent>) {
        for d in detections.drain(..) {
            if let Detection::Event(e) = d
                && e.kind == EventKind::InitialContact
            {
                self.counters.published += 1;
                self.pending.push_back(e);
                out.push(e);
            }
        }
    }

    /// A final contact of the stream (in the order the final detector publishes them): the
    /// early contact it confirms; the early ones before it that none took are retracted.
    pub fn revise(&mut self, final_contact: &GaitEvent) -> Revision {
        let none = Revision {
            confirms: None,
            side_changed: false,
        };
        if final_contact.kind != EventKind::InitialContact {
            return none;
        }
        let t = final_contact.t_s;
        while self
            .pending
            .front()
            .is_some_and(|e| e.t_s < t - SAME_CONTACT_S)
        {
            self.pending.pop_front();
            self.counters.retracted += 1;
        }
        match self.pending.front() {
            Some(e) if e.t_s <= t + SAME_CONTACT_S => {
                let e = *e;
                self.pending.pop_front();
                self.counters.confirmed += 1;
                let side_changed =
                    e.side != final_contact.side && final_contact.side != Side::Unknown;
                if side_changed {
                    self.counters.sides_revised += 1;
                }
                Revision {
                    confirms: Some(e.index),
                    side_changed,
                }
            }
            _ => {
                self.counters.missed += 1;
                none
            }
        }
    }

    /// The end of the final stream: the early contacts still waiting are retracted.
    pub fn close(&mut self) {
        self.counters.retracted += self.pending.len() as u64;
        self.pending.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detector::walking_sample;

    /// A steady synthetic walk (contacts where the vertical bounce rises fastest, the yaw
    /// rate's sign alternating with the feet): every early contact comes within a second, is
    /// confirmed by a final one with its side, and none is retracted.
    #[test]
    fn early_contacts_come_within_a_second_and_the_final_ones_confirm_them() {
        let params = DetectorParams::default();
        let mut final_detector = EventDetector::new(params);
        let mut early = EarlyContacts::new(&params);
        let step = 0.55;
        let (mut finals, mut earlies, mut detections) = (Vec::new(), Vec::new(), Vec::new());
        let mut revisions = Vec::new();
        let mut latencies = Vec::new();
        for i in 0..3000 {
            let t = i as f64 / 100.0;
            let s = walking_sample(t, step);
            let before = earlies.len();
            early.push(s, &mut earlies);
            for e in &earlies[before..] {
                latencies.push(t - e.t_s);
            }
            final_detector.push_into(s, &mut detections);
            for d in detections.drain(..) {
                if let Detection::Event(e) = d
                    && e.kind == EventKind::InitialContact
                {
                    revisions.push(early.revise(&e));
                    finals.push(e);
                }
            }
        }
        early.finish(&mut earlies);
        detections.extend(final_detector.finish());
        for d in detections.drain(..) {
            if let Detection::Event(e) = d
                && e.kind == EventKind::InitialContact
            {
                revisions.push(early.revise(&e));
                finals.push(e);
            }
        }
        early.close();
        assert!(finals.len() >= 50, "{}", finals.len());
        // The contacts of the walk's last second come out at its end (finish), not later.
        let max = latencies.iter().copied().fold(0.0, f64::max);
        assert!(max <= 0.1 + 0.6 + 0.25 + 0.01 + 1e-9, "{max}");
        let c = early.counters;
        assert_eq!(c.published, earlies.len() as u64);
        // The first second of walking is not yet known as walking by the short look-ahead,
        // and nothing else is missed.
        assert!(c.missed <= 2, "{c:?}");
        assert_eq!(c.retracted, 0, "{c:?}");
        assert_eq!(c.sides_revised, 0, "{c:?}");
        assert_eq!(c.confirmed + c.missed, finals.len() as u64);
        // A confirmed early contact is the final one's time within a few samples.
        for (f, r) in finals.iter().zip(&revisions) {
            if let Some(index) = r.confirms {
                let e = earlies
                    .iter()
                    .find(|e| e.index == index)
                    .expect("its early contact");
                assert!((e.t_s - f.t_s).abs() <= 0.03, "{e:?} {f:?}");
                assert_eq!(e.side, f.side);
            }
        }
    }

    #[test]
    fn an_early_contact_no_final_one_takes_is_retracted() {
        let mut early = EarlyContacts::new(&DetectorParams::default());
        let contact = |t_s: f64, index: u64| GaitEvent {
            t_s,
            boundary_s: t_s,
            kind: EventKind::InitialContact,
            side: Side::Left,
            bout: 0,
            index,
            step_period_s: 0.55,
            decided_at_s: t_s,
            side_confidence: 0.9,
        };
        early
            .pending
            .extend([contact(1.0, 1), contact(1.3, 2), contact(1.9, 3)]);
        // The final detector saw 1.02 (confirms 1), then 1.85 with the other side (1.3 retracted).
        let r = early.revise(&contact(1.02, 7));
        assert_eq!(r.confirms, Some(1));
        let mut right = contact(1.85, 8);
        right.side = Side::Right;
        assert_eq!(
            early.revise(&right),
            Revision {
                confirms: Some(3),
                side_changed: true
            }
        );
        assert_eq!(early.revise(&contact(2.4, 9)).confirms, None);
        early.close();
        assert_eq!(
            early.counters,
            EarlyCounters {
                published: 0,
                confirmed: 2,
                sides_revised: 1,
                retracted: 1,
                missed: 1
            }
        );
    }
}
