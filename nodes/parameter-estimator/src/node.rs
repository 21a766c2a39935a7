//! The parameter-estimator node: `gait/<device>/orientation` + `gait/<device>/events` →
//! `gait/<device>/steps` (gait.v1.Step), `strides` (gait.v1.Stride) and `bouts`
//! (gait.v1.WalkingBout, when a bout ends), each as soon as its last contact is known.
use std::time::Duration;

use gait_event_detector::node::{ns_at, side_message};
use gait_event_detector::{EventKind, GaitEvent, Side};
use gait_runtime::{BusArgs, Node, Publisher, keys};
use gait_schemas::Stamped;
use gait_schemas::time::timestamp_from_ns;
use gait_schemas::v1::{
    CycleCurve, GaitEvent as GaitEventMessage, GaitEventType, Header, Orientation,
    Side as SideMessage, Statistic, Step as StepMessage, Stride as StrideMessage, WalkingBout,
};

use crate::estimator::{EstimatorParams, Output, ParameterEstimator, PelvisSample, Stat};

#[derive(clap::Args, Debug, Clone)]
pub struct ParameterEstimatorArgs {
    /// Height of the sensor above the floor when standing (the pendulum length), m
    #[arg(long, default_value_t = EstimatorParams::default().leg_length_m)]
    pub leg_length: f64,
    /// Multiplier of the inverted pendulum's step length
    #[arg(long, default_value_t = EstimatorParams::default().step_length_factor)]
    pub step_factor: f64,
    #[arg(long, env = "GAIT_DEVICE", default_value = "lb01")]
    pub device: String,
    #[arg(long, env = "GAIT_NODE_NAME", default_value = "parameter-estimator")]
    pub name: String,
    #[command(flatten)]
    pub bus: BusArgs,
}

fn statistic(s: &Stat) -> Option<Statistic> {
    Some(Statistic {
        mean: s.mean,
        sd: s.sd,
        count: s.count as u32,
    })
}

struct Wiring {
    core: ParameterEstimator,
    /// Everything published, for the end-of-session table.
    steps_done: Vec<crate::estimator::Step>,
    strides_done: Vec<crate::estimator::Stride>,
    bouts_done: Vec<crate::estimator::Bout>,
    turns: usize,
    device: String,
    t0_ns: Option<u64>,
    steps: Publisher<StepMessage>,
    strides: Publisher<StrideMessage>,
    bouts: Publisher<WalkingBout>,
}

/// The sensor's tilt from the message's orientation (as `gait analyze` computes it).
fn motion_up(m: &Orientation) -> [f64; 3] {
    let q = m.orientation.unwrap_or_default();
    gait_event_detector::up_in_sensor([q.w, q.x, q.y, q.z])
}

impl Wiring {
    fn sample(&mut self, m: &Orientation) {
        let ns = m.stamp_ns().unwrap_or(0);
        let t0 = *self.t0_ns.get_or_insert(ns);
        let t_s = ns.saturating_sub(t0) as f64 * 1e-9;
        // The same vertical acceleration and yaw rate the event detector reads.
        let motion = gait_event_detector::node::motion_sample(m, t_s);
        self.core.push_sample(PelvisSample {
            t_s,
            vertical_acc_mps2: motion.vertical_acc_mps2,
            yaw_rate_radps: motion.yaw_rate_radps,
            angles_deg: [m.obliquity_deg, m.tilt_deg, m.rotation_deg],
            up_in_sensor: motion_up(m),
        });
    }

    async fn event(&mut self, m: &GaitEventMessage) -> anyhow::Result<()> {
        let Some(t0) = self.t0_ns else { return Ok(()) };
        let ns = m.stamp_ns().unwrap_or(0);
        let kind = match GaitEventType::try_from(m.r#type) {
            Ok(GaitEventType::InitialContact) => EventKind::InitialContact,
            Ok(GaitEventType::FinalContact) => EventKind::FinalContact,
            _ => return Ok(()),
        };
        let side = match SideMessage::try_from(m.side) {
            Ok(SideMessage::Left) => Side::Left,
            Ok(SideMessage::Right) => Side::Right,
            _ => Side::Unknown,
        };
        let e = GaitEvent {
            t_s: ns.saturating_sub(t0) as f64 * 1e-9,
            kind,
            side,
            bout: m.bout_index,
            index: m.event_index,
            step_period_s: 0.0,
            decided_at_s: 0.0,
            side_confidence: f64::from(m.confidence),
        };
        let outputs = self.core.push_event(e);
        self.publish(outputs).await
    }

    async fn publish(&mut self, outputs: Vec<Output>) -> anyhow::Result<()> {
        let t0 = self.t0_ns.unwrap_or(0);
        let ts = |t_s: f64| Some(timestamp_from_ns(ns_at(t0, t_s)));
        let header = |t_s: f64, device: &str| {
            Some(Header {
                stamp: ts(t_s),
                seq: 0,
                device_id: device.to_owned(),
                frame_id: String::new(),
            })
        };
        let p = *self.core.params();
        for o in outputs {
            match o {
                Output::Step(s) => {
                    println!(
                        "step {:>4} {:<5} {:>5.2} m {:>5.2} s ({:.0} steps/min)",
                        s.index,
                        format!("{:?}", s.side).to_lowercase(),
                        s.length_m,
                        s.duration_s,
                        60.0 / s.duration_s
                    );
                    self.steps_done.push(s);
                    let mut m = StepMessage {
                        header: header(s.end_s, &self.device),
                        step_index: s.index,
                        side: side_message(s.side) as i32,
                        start_ic: ts(s.start_s),
                        end_ic: ts(s.end_s),
                        step_time_s: s.duration_s,
                        step_length_m: s.length_m,
                        pelvis_excursion_m: s.excursion_m,
                        cadence_spm: 60.0 / s.duration_s,
                        bout_index: s.bout,
                        quality_flags: 0,
                        heading_change_deg: s.heading_change_deg,
                    };
                    self.steps.put(&mut m).await?;
                }
                Output::Stride(s) => {
                    self.strides_done.push(s);
                    let mut m = StrideMessage {
                        header: header(s.end_s, &self.device),
                        stride_index: s.index,
                        side: side_message(s.side) as i32,
                        start_ic: ts(s.start_s),
                        end_ic: ts(s.end_s),
                        stride_time_s: s.duration_s,
                        stride_length_m: s.length_m,
                        speed_mps: s.speed_mps,
                        stance_time_s: s.stance_s.unwrap_or(f64::NAN),
                        swing_time_s: s.swing_s.unwrap_or(f64::NAN),
                        double_support_time_s: s.double_support_s.unwrap_or(f64::NAN),
                        stance_percent: s.stance_s.map_or(f64::NAN, |x| 100.0 * x / s.duration_s),
                        swing_percent: s.swing_s.map_or(f64::NAN, |x| 100.0 * x / s.duration_s),
                        bout_index: s.bout,
                        quality_flags: 0,
                    };
                    self.strides.put(&mut m).await?;
                }
                Output::Bout(b) => {
                    println!(
                        "bout {}: {} steps in {:.1} s, cadence {:.1} steps/min, speed {:.2} m/s, stride length {:.2} m",
                        b.index,
                        b.n_steps,
                        b.end_s - b.start_s,
                        b.cadence_steps_per_min,
                        b.walking_speed_mps,
                        b.stride_length_m.mean
                    );
                    self.bouts_done.push(b.clone());
                    let mut m = WalkingBout {
                        header: header(b.end_s, &self.device),
                        bout_index: b.index,
                        start: ts(b.start_s),
                        end: ts(b.end_s),
                        steps: b.n_steps as u32,
                        turns: 0,
                        cadence_spm: Some(Statistic {
                            mean: b.cadence_steps_per_min,
                            sd: f64::NAN,
                            count: b.n_steps as u32,
                        }),
                        speed_mps: Some(Statistic {
                            mean: b.walking_speed_mps,
                            sd: f64::NAN,
                            count: b.n_strides as u32,
                        }),
                        step_length_m: statistic(&b.step_length_m),
                        stride_length_m: statistic(&b.stride_length_m),
                        step_time_s: statistic(&b.step_time_s),
                        stride_time_s: statistic(&b.stride_time_s),
                        stance_percent: statistic(&b.stance_percent),
                        swing_percent: statistic(&Stat {
                            mean: 100.0 - b.stance_percent.mean,
                            ..b.stance_percent
                        }),
                        step_time_cv_percent: b.step_time_cv_percent,
                        step_time_asymmetry_percent: b.step_time_asymmetry_percent,
                        step_length_asymmetry_percent: b.step_length_asymmetry_percent,
                        pelvis_curves: b
                            .pelvis
                            .iter()
                            .map(|c| CycleCurve {
                                angle: c.angle.into(),
                                mean_deg: c.mean_deg.clone(),
                                sd_deg: c.sd_deg.clone(),
                                cycles: c.cycles as u32,
                                side: side_message(c.side) as i32,
                            })
                            .collect(),
                        parameters: [
                            ("leg_length_m".to_owned(), p.leg_length_m.to_string()),
                            (
                                "step_length_factor".to_owned(),
                                p.step_length_factor.to_string(),
                            ),
                        ]
                        .into(),
                        open: false,
                    };
                    self.bouts.put(&mut m).await?;
                }
            }
        }
        Ok(())
    }
}

pub async fn run(args: ParameterEstimatorArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.leg_length.is_finite() && (0.3..=1.5).contains(&args.leg_length),
        "--leg-length {}: give the sensor's height above the floor in metres (0.3–1.5)",
        args.leg_length
    );
    let params = EstimatorParams {
        leg_length_m: args.leg_length,
        step_length_factor: args.step_factor,
        ..EstimatorParams::default()
    };
    let node = Node::open(&args.name, &args.device, &args.bus).await?;
    let mut samples = node
        .inbox::<Orientation>(&keys::stream(&args.device, keys::ORIENTATION))
        .await?;
    let mut events = node
        .inbox::<GaitEventMessage>(&keys::stream(&args.device, keys::EVENTS))
        .await?;
    let mut turns = node
        .inbox::<gait_schemas::v1::Turn>(&keys::stream(&args.device, keys::TURNS))
        .await?;
    let mut w = Wiring {
        core: ParameterEstimator::new(params),
        steps_done: Vec::new(),
        strides_done: Vec::new(),
        bouts_done: Vec::new(),
        turns: 0,
        device: args.device.clone(),
        t0_ns: None,
        steps: node.publisher::<StepMessage>(keys::STEPS).await?,
        strides: node.publisher::<StrideMessage>(keys::STRIDES).await?,
        bouts: node.publisher::<WalkingBout>(keys::BOUTS).await?,
    };
    let _status = node.start_status().await?;
    let shutdown = gait_runtime::shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            r = samples.recv() => match r { Some(r) => w.sample(&r.message), None => break },
            r = events.recv() => match r {
                Some(r) => {
                    w.event(&r.message).await?;
                    let c = w.core.counters;
                    node.counters.set("short_bouts", c.short_bouts as f64);
                    node.counters.set("unsteady_posture_bouts", c.unsteady_posture_bouts as f64);
                    node.counters
                        .set("implausible_excursion_bouts", c.implausible_excursion_bouts as f64);
                    node.counters.set("late_events", c.late_events as f64);
                }
                None => break,
            },
            r = turns.recv() => match r { Some(_) => w.turns += 1, None => break },
        }
    }
    while let Ok(Some(r)) = tokio::time::timeout(Duration::from_millis(100), samples.recv()).await {
        w.sample(&r.message);
    }
    while let Ok(Some(r)) = tokio::time::timeout(Duration::from_millis(300), events.recv()).await {
        w.event(&r.message).await?;
    }
    let tail = w.core.finish();
    w.publish(tail).await?;
    let session = crate::session::Session {
        steps: &w.steps_done,
        strides: &w.strides_done,
        bouts: &w.bouts_done,
        turns: w.turns,
    };
    if !w.bouts_done.is_empty() {
        println!("\n{}", session.table());
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = node.close().await;
    Ok(())
}
