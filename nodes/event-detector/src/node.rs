//! The event-detector node: `gait/<device>/orientation` → `gait/<device>/events`
//! (gait.v1.GaitEvent, 2–7 s after the contact: typically 3.6) and `gait/<device>/turns` (gait.v1.Turn).
use std::time::Duration;

use gait_runtime::{BusArgs, Node, Publisher, keys};
use gait_schemas::Stamped;
use gait_schemas::time::timestamp_from_ns;
use gait_schemas::v1::{
    GaitEvent as GaitEventMessage, GaitEventType, Header, Orientation, Side as SideMessage,
    Turn as TurnMessage,
};

use crate::detector::{
    Detection, DetectorParams, EventDetector, EventKind, MotionSample, Side, yaw_rate,
};

#[derive(clap::Args, Debug, Clone)]
pub struct EventDetectorArgs {
    #[arg(long, env = "GAIT_DEVICE", default_value = "lb01")]
    pub device: String,
    #[arg(long, env = "GAIT_NODE_NAME", default_value = "event-detector")]
    pub name: String,
    #[command(flatten)]
    pub bus: BusArgs,
}

/// The detector's input from an orientation message.
pub fn motion_sample(m: &Orientation, t_s: f64) -> MotionSample {
    let q = m.orientation.unwrap_or_default();
    let w = m.angular_velocity_radps.unwrap_or_default();
    MotionSample {
        t_s,
        vertical_acc_mps2: m.earth_acc_mps2.map_or(f64::NAN, |a| a.z),
        yaw_rate_radps: yaw_rate([q.w, q.x, q.y, q.z], [w.x, w.y, w.z]),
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

struct Outputs {
    device: String,
    events: Publisher<GaitEventMessage>,
    turns: Publisher<TurnMessage>,
}

impl Outputs {
    async fn publish(&mut self, t0: u64, detections: Vec<Detection>) -> anyhow::Result<()> {
        let header = |t_s: f64| {
            Some(Header {
                stamp: Some(timestamp_from_ns(ns_at(t0, t_s))),
                seq: 0,
                device_id: self.device.clone(),
                frame_id: String::new(),
            })
        };
        for d in detections {
            match d {
                Detection::Event(e) => {
                    let mut m = GaitEventMessage {
                        header: header(e.t_s),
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
                    };
                    self.events.put(&mut m).await?;
                }
                Detection::Turn(t) => {
                    let mut m = TurnMessage {
                        header: header(t.end_s),
                        turn_index: t.index,
                        start: Some(timestamp_from_ns(ns_at(t0, t.start_s))),
                        end: Some(timestamp_from_ns(ns_at(t0, t.end_s))),
                        angle_deg: t.angle_deg,
                        peak_rate_dps: t.peak_rate_dps,
                    };
                    self.turns.put(&mut m).await?;
                }
            }
        }
        Ok(())
    }
}

pub async fn run(args: EventDetectorArgs) -> anyhow::Result<()> {
    let mut core = EventDetector::new(DetectorParams::default());
    let node = Node::open(&args.name, &args.device, &args.bus).await?;
    let mut inbox = node
        .inbox::<Orientation>(&keys::stream(&args.device, keys::ORIENTATION))
        .await?;
    let mut out = Outputs {
        device: args.device.clone(),
        events: node.publisher::<GaitEventMessage>(keys::EVENTS).await?,
        turns: node.publisher::<TurnMessage>(keys::TURNS).await?,
    };
    let _status = node.start_status().await?;
    let mut t0_ns: Option<u64> = None;
    let shutdown = gait_runtime::shutdown_signal();
    tokio::pin!(shutdown);
    let mut handle = async |m: &Orientation,
                            core: &mut EventDetector,
                            out: &mut Outputs|
           -> anyhow::Result<()> {
        let ns = m.stamp_ns().unwrap_or(0);
        let t0 = *t0_ns.get_or_insert(ns);
        let detections = core.push(motion_sample(m, ns.saturating_sub(t0) as f64 * 1e-9));
        out.publish(t0, detections).await
    };
    loop {
        let received = tokio::select! {
            _ = &mut shutdown => break,
            r = inbox.recv() => r,
        };
        let Some(r) = received else { break };
        handle(&r.message, &mut core, &mut out).await?;
        let c = core.counters;
        node.counters
            .set("initial_contacts", c.initial_contacts as f64);
        node.counters.set("final_contacts", c.final_contacts as f64);
        node.counters.set("turns", c.turns as f64);
        node.counters
            .set("skipped_samples", c.skipped_non_finite as f64);
        node.counters
            .set("interpolated_samples", c.interpolated_samples as f64);
        node.counters.set("long_gaps", c.long_gaps as f64);
        node.counters.set("sides_outvoted", c.sides_outvoted as f64);
    }
    // A stop loses nothing: samples already delivered are processed, then the last seconds
    // are decided with the samples there are.
    while let Ok(Some(r)) = tokio::time::timeout(Duration::from_millis(100), inbox.recv()).await {
        handle(&r.message, &mut core, &mut out).await?;
    }
    let tail = core.finish();
    out.publish(t0_ns.unwrap_or(0), tail).await?;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = node.close().await;
    Ok(())
}
