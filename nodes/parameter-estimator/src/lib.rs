//! The parameter-estimator node: `orientation` + `events` → `steps`, `strides` and `bouts`
//! (when a bout ends), each as soon as its last contact is known; prints each step and the
//! session's table at the end. The method is `gait_parameters::estimator`'s.
//! The two inputs are merged in time ([`merge`]): a replay at full speed gives what real time does.
mod merge;

use gait_event_detector::{motion_sample, ns_at, side_message};
use gait_model::{EventKind, GaitEvent, Operator, Side, Stat};
use gait_parameters::estimator::{
    EstimatorInput, EstimatorParams, Output, ParameterEstimator, PelvisSample,
};
use gait_runtime::{Counters, NodeOperator, Outbox, Wiring};
use gait_schemas::Stamped;
use gait_schemas::time::timestamp_from_ns;
use gait_schemas::topics::{BOUTS, EVENTS, EVENTS_PROGRESS, ORIENTATION, STEPS, STRIDES, TURNS};
use gait_schemas::v1::{
    CycleCurve, GaitEvent as GaitEventMessage, GaitEventType, Header, Orientation, Progress,
    Side as SideMessage, Statistic, Step as StepMessage, Stride as StrideMessage, Turn,
    WalkingBout,
};

#[derive(clap::Args, Debug, Clone)]
pub struct ParameterEstimatorArgs {
    /// Height of the sensor above the floor when standing (the pendulum length), m
    #[arg(long, default_value_t = EstimatorParams::default().leg_length_m)]
    pub leg_length: f64,
    /// Multiplier of the inverted pendulum's step length
    #[arg(long, default_value_t = EstimatorParams::default().step_length_factor)]
    pub step_factor: f64,
}

fn statistic(s: &Stat) -> Option<Statistic> {
    Some(Statistic {
        mean: s.mean,
        sd: s.sd,
        count: s.count as u32,
    })
}

/// What the node reads.
pub enum Input {
    Sample(Orientation),
    Event(GaitEventMessage),
    Turn(Turn),
    Progress(Progress),
}

pub struct ParameterEstimatorNode {
    core: ParameterEstimator,
    /// Everything sent, for the end-of-session table.
    /// The end-of-session table as running sums, and the steps and strides of the bouts not yet
    /// closed (memory stays flat however long the session).
    totals: gait_parameters::session::SessionTotals,
    open_steps: Vec<gait_model::Step>,
    open_strides: Vec<gait_model::Stride>,
    turns: usize,
    device: String,
    /// The stamp of the first sample: the core's times count from it.
    t0_ns: Option<u64>,
    /// Messages without a stamp, skipped (a time cannot be made up for them).
    unstamped: u64,
    /// Events older than the first sample, skipped (after a restart of this node).
    events_before_samples: u64,
    /// The samples and the events in the order the detector saw them.
    merge: merge::TimeMerge,
    merged: Vec<EstimatorInput>,
    outputs: Vec<Output>,
}

/// The sensor's tilt from the message's orientation (as `gait analyze` computes it).
fn motion_up(m: &Orientation) -> [f64; 3] {
    let q = m.orientation.unwrap_or_default();
    gait_model::quat::up_in_sensor([q.w, q.x, q.y, q.z])
}

impl ParameterEstimatorNode {
    fn sample(&self, m: &Orientation, ns: u64, t0: u64) -> PelvisSample {
        let t_s = ns.saturating_sub(t0) as f64 * 1e-9;
        // The same vertical acceleration and yaw rate the event detector reads.
        let motion = motion_sample(m, t_s);
        PelvisSample {
            t_s,
            vertical_acc_mps2: motion.vertical_acc_mps2,
            yaw_rate_radps: motion.yaw_rate_radps,
            angles_deg: [m.obliquity_deg, m.tilt_deg, m.rotation_deg],
            up_in_sensor: motion_up(m),
        }
    }

    /// The core's event, if it is not before the first sample (a node restarted while the
    /// detector still held older contacts: there are no samples to measure them on).
    fn event(m: &GaitEventMessage, ns: u64, t0: u64) -> Option<GaitEvent> {
        if ns < t0 {
            return None;
        }
        let kind = match GaitEventType::try_from(m.r#type) {
            Ok(GaitEventType::InitialContact) => EventKind::InitialContact,
            Ok(GaitEventType::FinalContact) => EventKind::FinalContact,
            _ => return None,
        };
        let side = match SideMessage::try_from(m.side) {
            Ok(SideMessage::Left) => Side::Left,
            Ok(SideMessage::Right) => Side::Right,
            _ => Side::Unknown,
        };
        let t_s = ns.saturating_sub(t0) as f64 * 1e-9;
        // On the same clock as the samples. A boundary lies a fraction of a step from its
        // contact: one before the samples, or further than a second away, is the stamp's.
        let boundary_s = m
            .step_boundary
            .as_ref()
            .and_then(gait_schemas::time::ns_from_timestamp)
            .filter(|&b| b >= t0 && b.abs_diff(ns) <= 1_000_000_000)
            .map_or(t_s, |b| (b - t0) as f64 * 1e-9);
        Some(GaitEvent {
            t_s,
            boundary_s,
            kind,
            side,
            bout: m.bout_index,
            index: m.event_index,
            step_period_s: 0.0,
            decided_at_s: 0.0,
            side_confidence: f64::from(m.confidence),
        })
    }

    /// The merged inputs through the core, and what it completed out.
    fn run_core(
        &mut self,
        merged: &mut Vec<EstimatorInput>,
        out: &mut Outbox,
    ) -> anyhow::Result<()> {
        let mut outputs = std::mem::take(&mut self.outputs);
        for input in merged.drain(..) {
            Operator::push(&mut self.core, input, &mut outputs);
        }
        let sent = self.send(&mut outputs, out);
        self.outputs = outputs;
        sent
    }

    fn send(&mut self, outputs: &mut Vec<Output>, out: &mut Outbox) -> anyhow::Result<()> {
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
        for o in outputs.drain(..) {
            match o {
                Output::Step(s) => {
                    gait_runtime::print_line(&format!(
                        "step {:>4} {:<5} {:>5.2} m {:>5.2} s ({:.0} steps/min)",
                        s.index,
                        format!("{:?}", s.side).to_lowercase(),
                        s.length_m,
                        s.duration_s,
                        60.0 / s.duration_s
                    ));
                    self.open_steps.push(s);
                    let m = StepMessage {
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
                    out.send(STEPS, m)?;
                }
                Output::Stride(s) => {
                    self.open_strides.push(s);
                    let m = StrideMessage {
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
                    out.send(STRIDES, m)?;
                }
                // Not a bout: its steps went out already, the status counts it.
                Output::LeftOut(b) => {
                    self.open_steps.retain(|s| s.bout != b.index);
                    self.open_strides.retain(|s| s.bout != b.index);
                }
                Output::Bout(b) => {
                    gait_runtime::print_line(&format!(
                        "bout {}: {} steps in {:.1} s, cadence {:.1} steps/min, speed {:.2} m/s, stride length {:.2} m",
                        b.index,
                        b.n_steps,
                        b.end_s - b.start_s,
                        b.cadence_steps_per_min,
                        b.walking_speed_mps,
                        b.stride_length_m.mean
                    ));
                    let (steps, strides) = (
                        self.open_steps
                            .iter()
                            .filter(|s| s.bout == b.index)
                            .copied()
                            .collect::<Vec<_>>(),
                        self.open_strides
                            .iter()
                            .filter(|s| s.bout == b.index)
                            .copied()
                            .collect::<Vec<_>>(),
                    );
                    self.totals.add_bout(&b, &steps, &strides);
                    self.open_steps.retain(|s| s.bout > b.index);
                    self.open_strides.retain(|s| s.bout > b.index);
                    let m = WalkingBout {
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
                    out.send(BOUTS, m)?;
                }
            }
        }
        Ok(())
    }
}

impl NodeOperator for ParameterEstimatorNode {
    type Args = ParameterEstimatorArgs;
    type Input = Input;
    const NAME: &'static str = "parameter-estimator";
    const ABOUT: &'static str = "gait/<device>/orientation + events (merged in time by events/progress) -> gait/<device>/steps, strides and walking bouts";

    fn new(args: ParameterEstimatorArgs, device: &str) -> anyhow::Result<Self> {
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
        Ok(ParameterEstimatorNode {
            core: ParameterEstimator::new(params),
            totals: Default::default(),
            open_steps: Vec::new(),
            open_strides: Vec::new(),
            turns: 0,
            device: device.to_owned(),
            t0_ns: None,
            unstamped: 0,
            events_before_samples: 0,
            merge: merge::TimeMerge::new(),
            merged: Vec::new(),
            outputs: Vec::new(),
        })
    }

    fn wiring(&self) -> Wiring<Input> {
        Wiring::new()
            .input(ORIENTATION, Input::Sample)
            .input(EVENTS, Input::Event)
            .input(TURNS, Input::Turn)
            .input(EVENTS_PROGRESS, Input::Progress)
            .output(STEPS)
            .output(STRIDES)
            .output(BOUTS)
    }

    fn push(&mut self, input: Input, out: &mut Outbox) -> anyhow::Result<()> {
        let mut merged = std::mem::take(&mut self.merged);
        match input {
            Input::Turn(_) => self.turns += 1,
            Input::Sample(m) => match m.stamp_ns() {
                Some(ns) => {
                    let t0 = *self.t0_ns.get_or_insert(ns);
                    self.merge.sample(self.sample(&m, ns, t0), &mut merged);
                }
                None => self.unstamped += 1,
            },
            Input::Event(m) => match (m.stamp_ns(), self.t0_ns) {
                (None, _) => self.unstamped += 1,
                // An event before any sample has nothing to be measured on.
                (Some(_), None) => self.events_before_samples += 1,
                (Some(ns), Some(t0)) => match Self::event(&m, ns, t0) {
                    Some(e) => {
                        let decided_at_s = e.t_s + m.detection_latency_s;
                        let seq = m.header.as_ref().map_or(0, |h| h.seq);
                        self.merge.event(e, decided_at_s, seq, &mut merged);
                    }
                    None => self.events_before_samples += u64::from(ns < t0),
                },
            },
            Input::Progress(m) => {
                if let (Some(ns), Some(t0)) = (m.stamp_ns(), self.t0_ns) {
                    let t_s = ns.saturating_sub(t0) as f64 * 1e-9;
                    self.merge.progress(t_s, m.events_before, &mut merged);
                }
            }
        }
        let sent = self.run_core(&mut merged, out);
        self.merged = merged;
        sent
    }

    fn finish(&mut self, out: &mut Outbox) -> anyhow::Result<()> {
        let mut merged = Vec::new();
        self.merge.finish(&mut merged);
        self.run_core(&mut merged, out)?;
        let mut outputs = Vec::new();
        Operator::finish(&mut self.core, &mut outputs);
        self.send(&mut outputs, out)?;
        self.totals.turns = self.turns;
        if self.totals.bouts() > 0 {
            gait_runtime::print_line(&format!("\n{}", self.totals.table()));
        }
        Ok(())
    }

    fn report(&self, status: &Counters) {
        let c = self.core.counters;
        status.set("short_bouts", c.short_bouts as f64);
        status.set("unsteady_posture_bouts", c.unsteady_posture_bouts as f64);
        status.set(
            "implausible_excursion_bouts",
            c.implausible_excursion_bouts as f64,
        );
        status.set("late_events", c.late_events as f64);
        status.set("unstamped_messages", self.unstamped as f64);
        status.set("events_before_samples", self.events_before_samples as f64);
        status.set("detector_restarts", c.detector_restarts as f64);
        status.set("held_samples", self.merge.held() as f64);
        status.set("released_unmerged", self.merge.released_unmerged as f64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A contact's step boundary goes over the bus as a time of its own and comes back on the
    /// samples' clock; a contact without one (a final contact, an older recording), or with one
    /// further from it than any step, is divided at its stamp.
    #[test]
    fn a_contacts_step_boundary_crosses_the_bus() {
        let t0 = 1_700_000_000_000_000_000;
        let contact = GaitEvent {
            t_s: 12.34,
            boundary_s: 12.31,
            kind: EventKind::InitialContact,
            side: Side::Left,
            bout: 1,
            index: 7,
            step_period_s: 0.55,
            decided_at_s: 14.0,
            side_confidence: 0.9,
        };
        let message = gait_event_detector::event_message(&contact, None, false, 0, t0);
        let ns = ns_at(t0, contact.t_s);
        let got = ParameterEstimatorNode::event(&message, ns, t0).unwrap();
        assert!((got.t_s - 12.34).abs() < 1e-9, "{got:?}");
        assert!((got.boundary_s - 12.31).abs() < 1e-9, "{got:?}");
        let unrefined = GaitEvent {
            boundary_s: contact.t_s,
            ..contact
        };
        let message = gait_event_detector::event_message(&unrefined, None, false, 0, t0);
        assert!(message.step_boundary.is_none());
        let got = ParameterEstimatorNode::event(&message, ns, t0).unwrap();
        assert_eq!(got.boundary_s, got.t_s);
        // A boundary no contact has (a damaged or made-up message): the stamp's.
        let far = GaitEvent {
            boundary_s: contact.t_s - 5.0,
            ..contact
        };
        let message = gait_event_detector::event_message(&far, None, false, 0, t0);
        let got = ParameterEstimatorNode::event(&message, ns, t0).unwrap();
        assert_eq!(got.boundary_s, got.t_s);
    }
}
