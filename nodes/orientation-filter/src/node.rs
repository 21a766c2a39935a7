//! The orientation-filter node: `gait/<device>/imu/calibrated` → `gait/<device>/orientation`
//! (gait.v1.Orientation: quaternion, pelvis angles, bias, earth-frame acceleration) and
//! `gait/<device>/tf` (foxglove.FrameTransform world → pelvis, for Foxglove's 3D panel).
use std::collections::VecDeque;
use std::time::Duration;

use gait_runtime::{BusArgs, Node, keys};
use gait_schemas::Stamped;
use gait_schemas::foxglove::{FrameTransform, Quaternion, Vector3};
use gait_schemas::v1::{FilterState, Header, ImuCalibrated, Orientation, StatusLevel};
use prost::Message;

use crate::estimator::{Estimate, ImuSample, OrientationEstimator, State};
use crate::offline::FilterArgs;
use crate::quat::{self, Vec3};

#[derive(clap::Args, Debug, Clone)]
pub struct OrientationFilterArgs {
    #[command(flatten)]
    pub filter: FilterArgs,
    #[arg(long, env = "GAIT_DEVICE", default_value = "lb01")]
    pub device: String,
    #[arg(long, env = "GAIT_NODE_NAME", default_value = "orientation-filter")]
    pub name: String,
    #[command(flatten)]
    pub bus: BusArgs,
}

/// What the node keeps of an input sample until its estimate comes out.
struct Source {
    stamp_ns: u64,
    seq: u64,
    frame: String,
}

fn vector(v: &Vec3) -> Vector3 {
    Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// The bus message of one estimate.
pub fn orientation_message(
    e: &Estimate,
    algorithm: &str,
    device: &str,
    source: (u64, u64, &str),
) -> Orientation {
    let (roll, pitch, yaw) = quat::euler_zyx(&e.q);
    Orientation {
        header: Some(Header {
            stamp: Some(gait_schemas::time::timestamp_from_ns(source.0)),
            seq: 0,
            device_id: device.to_owned(),
            frame_id: source.2.to_owned(),
        }),
        orientation: Some(Quaternion {
            x: e.q.i,
            y: e.q.j,
            z: e.q.k,
            w: e.q.w,
        }),
        obliquity_deg: roll.to_degrees(),
        tilt_deg: pitch.to_degrees(),
        rotation_deg: yaw.to_degrees(),
        gyr_bias_radps: Some(vector(&e.gyr_bias)),
        earth_acc_mps2: Some(vector(&e.earth_acc)),
        state: match e.state {
            State::Initializing => FilterState::Initializing,
            State::Converged => FilterState::Converged,
            State::AtRest => FilterState::AtRest,
            State::Degraded => FilterState::Degraded,
        } as i32,
        algorithm: algorithm.to_owned(),
        source_seq: source.1,
        angular_velocity_radps: Some(vector(&e.gyr)),
    }
}

/// Subscriber → core → publishers.
struct Wiring {
    core: OrientationEstimator,
    algorithm: String,
    device: String,
    pending: VecDeque<Source>,
    t0_ns: Option<u64>,
    warned_mag: bool,
}

impl Wiring {
    async fn handle(
        &mut self,
        m: &ImuCalibrated,
        node: &Node,
        out: &mut gait_runtime::Publisher<Orientation>,
        tf: &gait_runtime::RawPublisher,
    ) -> anyhow::Result<()> {
        let stamp_ns = m.stamp_ns().unwrap_or(0);
        let t0 = *self.t0_ns.get_or_insert(stamp_ns);
        let v = |v: Option<Vector3>| {
            let v = v.unwrap_or_default();
            Vec3::new(v.x, v.y, v.z)
        };
        if self.core.config().use_mag && !m.has_mag && !self.warned_mag {
            self.warned_mag = true;
            node.counters.report(
                StatusLevel::Warn,
                "--mag given but the samples carry no magnetometer: 6D only",
            );
        }
        let sample = ImuSample {
            t_s: stamp_ns.saturating_sub(t0) as f64 * 1e-9,
            acc: v(m.acc_mps2),
            gyr: v(m.gyr_radps),
            mag: m.has_mag.then(|| v(m.mag_ut)),
        };
        let skipped = self.core.counters.skipped_non_finite;
        let estimates = self.core.push(sample);
        if self.core.counters.skipped_non_finite == skipped {
            self.pending.push_back(Source {
                stamp_ns,
                seq: m.header.as_ref().map_or(0, |h| h.seq),
                frame: m
                    .header
                    .as_ref()
                    .map_or("imu", |h| h.frame_id.as_str())
                    .to_owned(),
            });
        }
        for e in estimates {
            let Some(source) = self.pending.pop_front() else {
                break;
            };
            let mut message = orientation_message(
                &e,
                &self.algorithm,
                &self.device,
                (source.stamp_ns, source.seq, &source.frame),
            );
            out.put(&mut message).await?;
            let transform = FrameTransform {
                timestamp: Some(gait_schemas::time::timestamp_from_ns(source.stamp_ns)),
                parent_frame_id: "world".into(),
                child_frame_id: if source.frame.is_empty() {
                    "imu".into()
                } else {
                    source.frame.clone()
                },
                // The pelvis about 1 m above the floor, so the 3D panel shows it standing.
                translation: Some(Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 1.0,
                }),
                rotation: message.orientation,
            };
            tf.put(transform.encode_to_vec()).await?;
        }
        let c = self.core.counters;
        node.counters.set("samples", c.samples as f64);
        node.counters
            .set("skipped_non_finite", c.skipped_non_finite as f64);
        node.counters.set("time_gaps", c.time_gaps as f64);
        node.counters
            .set("bridged_samples", c.bridged_samples as f64);
        node.counters.set("acc_rejected", c.acc_rejected as f64);
        node.counters.set("rest_samples", c.rest_samples as f64);
        Ok(())
    }
}

pub async fn run(args: OrientationFilterArgs) -> anyhow::Result<()> {
    let config = args.filter.config()?;
    let algorithm = format!(
        "{}{}{}",
        config.algorithm.name(),
        if config.use_mag { "-9d" } else { "-6d" },
        if args.filter.published {
            "-published"
        } else {
            ""
        }
    );
    let core = OrientationEstimator::new(config);
    let node = Node::open(&args.name, &args.device, &args.bus).await?;
    let mut inbox = node
        .inbox::<ImuCalibrated>(&keys::stream(&args.device, keys::IMU_CALIBRATED))
        .await?;
    let mut out = node.publisher::<Orientation>(keys::ORIENTATION).await?;
    let tf = node
        .raw_publisher(
            &keys::stream(&args.device, keys::TF),
            "foxglove.FrameTransform",
        )
        .await?;
    let _status = node.start_status().await?;
    let mut wiring = Wiring {
        core,
        algorithm,
        device: args.device.clone(),
        pending: VecDeque::new(),
        t0_ns: None,
        warned_mag: false,
    };
    let shutdown = gait_runtime::shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        let received = tokio::select! {
            _ = &mut shutdown => break,
            r = inbox.recv() => r,
        };
        let Some(r) = received else { break };
        wiring.handle(&r.message, &node, &mut out, &tf).await?;
    }
    // Samples already delivered are still processed: a stop loses nothing that arrived.
    while let Ok(Some(r)) = tokio::time::timeout(Duration::from_millis(100), inbox.recv()).await {
        wiring.handle(&r.message, &node, &mut out, &tf).await?;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = node.close().await;
    Ok(())
}
