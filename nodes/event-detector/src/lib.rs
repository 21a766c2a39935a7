//! The event-detector node: `orientation` → `events` (initial and final contacts with their
//! side), `events/early` (initial contacts within a second, provisional), `turns` and
//! `events/progress` (how far the input is decided, for a node that merges the events with it). The
//! method is `gait_events::detector`'s, the early contacts `gait_events::early`'s.
use gait_events::{
    Detection, DetectorParams, EarlyContacts, EventDetector, GaitEvent, MotionSample,
    horizontal_in_sensor, up_in_sensor, yaw_rate,
};
use gait_model::{EventKind, Side};
use gait_runtime::{Counters, NodeOperator, Outbox, Wiring};
use gait_schemas::Stamped;
use gait_schemas::time::timestamp_from_ns;
use gait_schemas::topics::{EARLY_EVENTS, EVENTS, EVENTS_PROGRESS, ORIENTATION, TURNS};
use gait_schemas::v1::{
    GaitEvent as GaitEventMessage, GaitEventType, Header, Orientation, Progress,
    Side as SideMessage, Turn as TurnMessage,
};

/// Stream time between two progress messages.
const PROGRESS_EVERY_NS: u64 = 500_000_000;

/// The event detector has no options of its own (its parameters are the validated defaults).
#[derive(clap::Args, Debug, Clone)]
pub struct EventDetectorArgs {}

/// The detector's input from an orientation message.
pub fn motion_sample(m: &Orientation, t_s: f64) -> MotionSample {
    let q = m.orientation.unwrap_or_default();
    let w = m.angular_velocity_radps.unwrap_or_default();
    let q = [q.w, q.x, q.y, q.z];
    MotionSample {
        t_s,
        vertical_acc_mps2: m.earth_acc_mps2.map_or(f64::NAN, |a| a.z),
        yaw_rate_radps: yaw_rate(q, [w.x, w.y, w.z]),
        horizontal_acc_mps2: m
            .earth_acc_mps2
            .map_or([f64::NAN; 3], |a| horizontal_in_sensor(q, [a.x, a.y, a.z])),
        up_in_sensor: up_in_sensor(q),
    }
}

pub fn side_message(s: Side) -> SideMessage {
    match s {
        Side::Left => SideMessage::Left,
        Side::Right => SideMessage::Right,
        Side::Unknown => SideMessage::Unknown,
    }
}

/// Unix ns of a time in seconds from the first sample.
pub fn ns_at(t0_ns: u64, t_s: f64) -> u64 {
    t0_ns.saturating_add_signed((t_s * 1e9).round() as i64)
}

pub struct EventDetectorNode {
    core: EventDetector,
    early: EarlyContacts,
    device: String,
    /// The stamp of the first sample: the core's times count from it.
    t0_ns: Option<u64>,
    /// Messages without a stamp, skipped (a time cannot be made up for them).
    unstamped: u64,
    detections: Vec<Detection>,
    early_contacts: Vec<GaitEvent>,
    /// The stamp of the last sample read, and of the last progress message sent.
    last_ns: Option<u64>,
    progress_sent_ns: Option<u64>,
    /// Messages sent on `events` (the progress says which ones it follows).
    events_sent: u64,
}

/// The message of a contact (`early` on `events/early`; `revises_early_index` on a final one).
pub fn event_message(
    e: &GaitEvent,
    header: Option<Header>,
    early: bool,
    revises: u64,
    t0_ns: u64,
) -> GaitEventMessage {
    GaitEventMessage {
        // Only where it differs from the stamp: a final contact's, or an unrefined contact's,
        // is the stamp itself.
        step_boundary: (e.boundary_s != e.t_s)
            .then(|| timestamp_from_ns(ns_at(t0_ns, e.boundary_s))),
        header,
        r#type: match e.kind {
            EventKind::InitialContact => GaitEventType::InitialContact,
            EventKind::FinalContact => GaitEventType::FinalContact,
        } as i32,
        side: side_message(e.side) as i32,
        event_index: e.index,
        confidence: e.side_confidence as f32,
        detection_latency_s: e.decided_at_s - e.t_s,
        method: "mccamley-onset".into(),
        bout_index: e.bout,
        early,
        revises_early_index: revises,
    }
}

impl EventDetectorNode {
    fn send(&mut self, out: &mut Outbox) -> anyhow::Result<()> {
        let t0 = self.t0_ns.unwrap_or(0);
        let device = self.device.clone();
        let header = |t_s: f64| {
            Some(Header {
                stamp: Some(timestamp_from_ns(ns_at(t0, t_s))),
                seq: 0,
                device_id: device.clone(),
                frame_id: String::new(),
            })
        };
        // The early contacts first: they are the newest news of this sample.
        for e in self.early_contacts.drain(..) {
            out.send(EARLY_EVENTS, event_message(&e, header(e.t_s), true, 0, t0))?;
        }
        for d in self.detections.drain(..) {
            match d {
                Detection::Event(e) => {
                    let revises = self.early.revise(&e).confirms.unwrap_or(0);
                    out.send(EVENTS, event_message(&e, header(e.t_s), false, revises, t0))?;
                    self.events_sent += 1;
                }
                Detection::Turn(t) => out.send(
                    TURNS,
                    TurnMessage {
                        header: header(t.end_s),
                        turn_index: t.index,
                        start: Some(timestamp_from_ns(ns_at(t0, t.start_s))),
                        end: Some(timestamp_from_ns(ns_at(t0, t.end_s))),
                        angle_deg: t.angle_deg,
                        peak_rate_dps: t.peak_rate_dps,
                    },
                )?,
            }
        }
        Ok(())
    }

    /// Says how far the input is decided (after the events it decided there).
    fn progress(&mut self, out: &mut Outbox, force: bool) -> anyhow::Result<()> {
        let Some(ns) = self.last_ns else {
            return Ok(());
        };
        let due = self
            .progress_sent_ns
            .is_none_or(|sent| ns >= sent.saturating_add(PROGRESS_EVERY_NS));
        if due || (force && self.progress_sent_ns != Some(ns)) {
            self.progress_sent_ns = Some(ns);
            let header = Some(Header {
                stamp: Some(timestamp_from_ns(ns)),
                seq: 0,
                device_id: self.device.clone(),
                frame_id: String::new(),
            });
            let events_before = self.events_sent;
            out.send(
                EVENTS_PROGRESS,
                Progress {
                    header,
                    events_before,
                },
            )?;
        }
        Ok(())
    }
}

impl NodeOperator for EventDetectorNode {
    type Args = EventDetectorArgs;
    type Input = Orientation;
    const NAME: &'static str = "event-detector";
    const ABOUT: &'static str = "gait/<device>/orientation -> gait/<device>/events (contacts, side), gait/<device>/events/early (within a second, provisional), gait/<device>/turns and gait/<device>/events/progress (how far it has decided)";

    fn new(_args: EventDetectorArgs, device: &str) -> anyhow::Result<Self> {
        Ok(EventDetectorNode {
            core: EventDetector::new(DetectorParams::default()),
            early: EarlyContacts::new(&DetectorParams::default()),
            device: device.to_owned(),
            t0_ns: None,
            unstamped: 0,
            detections: Vec::new(),
            early_contacts: Vec::new(),
            last_ns: None,
            progress_sent_ns: None,
            events_sent: 0,
        })
    }

    fn wiring(&self) -> Wiring<Orientation> {
        Wiring::new()
            .input(ORIENTATION, |m| m)
            .output(EVENTS)
            .output(EARLY_EVENTS)
            .output(TURNS)
            .output(EVENTS_PROGRESS)
    }

    fn push(&mut self, m: Orientation, out: &mut Outbox) -> anyhow::Result<()> {
        let Some(ns) = m.stamp_ns() else {
            self.unstamped += 1;
            return Ok(());
        };
        let t0 = match self.t0_ns {
            Some(t0) => t0,
            None => {
                // Hops on the stream's clock: a restarted node decides the intervals it
                // would have (and `gait analyze` does).
                self.core.align_hops(ns);
                self.early.align_hops(ns);
                // The calibrator (or import) says whether the samples are in body axes.
                if m.header.as_ref().is_some_and(|h| h.frame_id == "pelvis") {
                    self.core.use_body_axes();
                    self.early.use_body_axes();
                }
                *self.t0_ns.insert(ns)
            }
        };
        // (A message older than the first is not after it: the core skips it as out of order.)
        let t_s = ns.saturating_sub(t0) as f64 * 1e-9;
        let sample = motion_sample(&m, t_s);
        self.early.push(sample, &mut self.early_contacts);
        self.core.push_into(sample, &mut self.detections);
        self.send(out)?;
        self.last_ns = Some(self.last_ns.map_or(ns, |l| l.max(ns)));
        self.progress(out, false)
    }

    fn finish(&mut self, out: &mut Outbox) -> anyhow::Result<()> {
        self.early.finish(&mut self.early_contacts);
        self.detections.extend(self.core.finish());
        self.send(out)?;
        self.early.close();
        self.progress(out, true)
    }

    fn report(&self, status: &Counters) {
        let c = self.core.counters;
        status.set("initial_contacts", c.initial_contacts as f64);
        status.set("final_contacts", c.final_contacts as f64);
        status.set("turns", c.turns as f64);
        status.set("skipped_samples", c.skipped_non_finite as f64);
        status.set("interpolated_samples", c.interpolated_samples as f64);
        status.set("long_gaps", c.long_gaps as f64);
        status.set("sides_outvoted", c.sides_outvoted as f64);
        status.set("sides_against_yaw_rule", c.sides_against_yaw_rule as f64);
        status.set("initiation_dropped", c.initiation_dropped as f64);
        status.set(
            "walking_through_turn_hops",
            c.walking_through_turn_hops as f64,
        );
        status.set("unstamped_samples", self.unstamped as f64);
        let e = self.early.counters;
        status.set("early_contacts", e.published as f64);
        status.set("early_confirmed", e.confirmed as f64);
        status.set("early_sides_revised", e.sides_revised as f64);
        status.set("early_retracted", e.retracted as f64);
        status.set("final_without_early", e.missed as f64);
    }
}
