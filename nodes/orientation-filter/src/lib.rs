//! The orientation-filter node: `gait/<device>/imu/calibrated` → `gait/<device>/orientation`
//! (gait.v1.Orientation: quaternion, pelvis angles, bias, earth-frame acceleration) and
//! `gait/<device>/tf` (foxglove.FrameTransform world → pelvis, for Foxglove's 3D panel).
use std::collections::VecDeque;

use gait_analysis::orientation::FilterArgs;
use gait_model::quat::{self, Vec3};
use gait_orientation::{Estimate, ImuSample, OrientationEstimator, State};
use gait_runtime::{Counters, NodeOperator, Outbox, Wiring};
use gait_schemas::Stamped;
use gait_schemas::foxglove::{FrameTransform, Quaternion, Vector3};
use gait_schemas::topics::{IMU_CALIBRATED, ORIENTATION, TF};
use gait_schemas::v1::{FilterState, Header, ImuCalibrated, Orientation, StatusLevel};

#[derive(clap::Args, Debug, Clone)]
pub struct OrientationFilterArgs {
    #[command(flatten)]
    pub filter: FilterArgs,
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

pub struct OrientationFilterNode {
    core: OrientationEstimator,
    /// Its name in every message, e.g. `basic-vqf-6d`.
    algorithm: String,
    device: String,
    /// The inputs whose estimates have not come out yet.
    pending: VecDeque<Source>,
    /// The stamp of the first sample: the core's times count from it.
    t0_ns: Option<u64>,
    /// Messages without a stamp, skipped (a time cannot be made up for them).
    unstamped: u64,
    /// `--mag` was given but the samples have no magnetometer (reported once).
    no_mag: bool,
    estimates: Vec<Estimate>,
}

impl NodeOperator for OrientationFilterNode {
    type Args = OrientationFilterArgs;
    type Input = ImuCalibrated;
    const NAME: &'static str = "orientation-filter";
    const ABOUT: &'static str = "gait/<device>/imu/calibrated -> gait/<device>/orientation and gait/<device>/tf (the pelvis in Foxglove's 3D panel)";

    fn new(args: OrientationFilterArgs, device: &str) -> anyhow::Result<Self> {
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
        Ok(OrientationFilterNode {
            core: OrientationEstimator::new(config),
            algorithm,
            device: device.to_owned(),
            pending: VecDeque::new(),
            t0_ns: None,
            unstamped: 0,
            no_mag: false,
            estimates: Vec::new(),
        })
    }

    fn wiring(&self) -> Wiring<ImuCalibrated> {
        Wiring::new()
            .input(IMU_CALIBRATED, |m| m)
            .output(ORIENTATION)
            .output(TF)
    }

    fn push(&mut self, m: ImuCalibrated, out: &mut Outbox) -> anyhow::Result<()> {
        let Some(stamp_ns) = m.stamp_ns() else {
            self.unstamped += 1;
            return Ok(());
        };
        let t0 = *self.t0_ns.get_or_insert(stamp_ns);
        let v = |v: Option<Vector3>| {
            let v = v.unwrap_or_default();
            Vec3::new(v.x, v.y, v.z)
        };
        self.no_mag |= self.core.config().use_mag && !m.has_mag;
        let sample = ImuSample {
            t_s: stamp_ns.saturating_sub(t0) as f64 * 1e-9,
            acc: v(m.acc_mps2),
            gyr: v(m.gyr_radps),
            mag: m.has_mag.then(|| v(m.mag_ut)),
        };
        let skipped = self.core.counters.skipped_non_finite;
        let mut estimates = std::mem::take(&mut self.estimates);
        self.core.push_into(sample, &mut estimates);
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
        let sent = self.send(&mut estimates, out);
        self.estimates = estimates;
        sent
    }

    fn finish(&mut self, out: &mut Outbox) -> anyhow::Result<()> {
        // Only a stream shorter than the filter's start window is still held.
        let mut estimates = self.core.finish();
        self.send(&mut estimates, out)
    }

    fn report(&self, status: &Counters) {
        let c = self.core.counters;
        status.set("samples", c.samples as f64);
        status.set("skipped_non_finite", c.skipped_non_finite as f64);
        status.set("time_gaps", c.time_gaps as f64);
        status.set("bridged_samples", c.bridged_samples as f64);
        status.set("acc_rejected", c.acc_rejected as f64);
        status.set("rest_samples", c.rest_samples as f64);
        status.set("unstamped_samples", self.unstamped as f64);
        if self.no_mag {
            status.report(
                StatusLevel::Warn,
                "--mag given but the samples carry no magnetometer: 6D only",
            );
        }
    }
}

impl OrientationFilterNode {
    fn send(&mut self, estimates: &mut Vec<Estimate>, out: &mut Outbox) -> anyhow::Result<()> {
        for e in estimates.drain(..) {
            let Some(source) = self.pending.pop_front() else {
                break;
            };
            let message = orientation_message(
                &e,
                &self.algorithm,
                &self.device,
                (source.stamp_ns, source.seq, &source.frame),
            );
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
            out.send(ORIENTATION, message)?;
            out.send(TF, transform)?;
        }
        Ok(())
    }
}
