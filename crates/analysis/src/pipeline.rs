//! The whole chain in process: orientation → events → parameters, sample by sample through the
//! same operators the nodes run (so a live session and `gait analyze` of its recording agree).
use gait_events::{
    Detection, DetectorCounters, DetectorParams, EventDetector, GaitEvent, MotionSample, SideSign,
    Turn,
};
use gait_model::Operator;
use gait_orientation::estimator::{Estimate, EstimatorConfig, ImuSample, OrientationEstimator};
use gait_orientation::quat;
use gait_parameters::estimator::{EstimatorCounters, EstimatorInput, Output};
use gait_parameters::{Bout, EstimatorParams, ParameterEstimator, PelvisSample, Step, Stride};

#[derive(Debug, Clone, serde::Serialize)]
pub struct AnalysisConfig {
    pub orientation: EstimatorConfig,
    pub detector: DetectorParams,
    pub parameters: EstimatorParams,
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Analysis {
    pub samples: usize,
    /// The input's own time of t = 0 (its first sample): every time here counts from it.
    pub time_origin_s: f64,
    pub duration_s: f64,
    pub events: Vec<GaitEvent>,
    pub turns: Vec<Turn>,
    pub steps: Vec<Step>,
    pub strides: Vec<Stride>,
    pub bouts: Vec<Bout>,
    /// Runs of contacts that make no walking bout, and why.
    pub left_out: Vec<gait_model::LeftOutBout>,
    /// (t_s, vertical acceleration) of every sample, when asked for (the report's plot).
    #[serde(skip)]
    pub trace: Vec<[f64; 2]>,
    /// What the event detector skipped, filled in and cut (gaps in the input's time stamps).
    pub detector: DetectorCounters,
    /// How the session's sign of the sides was decided.
    pub side_sign: SideSign,
    /// Bouts of contacts the parameter estimator left out, by reason.
    pub estimator: EstimatorCounters,
    /// Samples the input held that its reader left out (non-finite, beyond any sensor's range,
    /// without a time stamp), and the same in words for the printed summary.
    pub input_skipped: u64,
    #[serde(skip)]
    pub input_skipped_text: String,
    /// The samples were in body axes (`--axes`, or a recording in frame `pelvis`): the sides'
    /// right is known, not learned from the yaw rate.
    #[serde(skip)]
    pub body_axes: bool,
}

impl Analysis {
    /// What the input's reader said: where its time starts and what it left out.
    pub fn read_from(&mut self, read: &gait_io::InputSummary) {
        self.time_origin_s = read.time_origin_s;
        self.input_skipped = read.skipped();
        self.input_skipped_text = read.skipped_text();
    }

    /// The turns overlapping `from`–`to` (`touching`: sharing an end counts). Turns come in time
    /// order and do not overlap each other, so two binary searches find them: a week of steps
    /// against a week of turns stays fast.
    pub fn turns_overlapping(&self, from: f64, to: f64, touching: bool) -> &[Turn] {
        let lo = self.turns.partition_point(|t| {
            if touching {
                t.end_s < from
            } else {
                t.end_s <= from
            }
        });
        let hi = self.turns.partition_point(|t| {
            if touching {
                t.start_s <= to
            } else {
                t.start_s < to
            }
        });
        &self.turns[lo..hi.max(lo)]
    }

    /// Every time moved onto the input's own clock (t + `time_origin_s`): to compare with a
    /// reference stamped on the input's axis.
    pub fn on_input_clock(mut self) -> Self {
        let o = self.time_origin_s;
        if o == 0.0 {
            return self;
        }
        for e in &mut self.events {
            e.t_s += o;
            e.decided_at_s += o;
        }
        for t in &mut self.turns {
            (t.start_s, t.end_s) = (t.start_s + o, t.end_s + o);
        }
        for s in &mut self.steps {
            (s.start_s, s.end_s) = (s.start_s + o, s.end_s + o);
        }
        for s in &mut self.strides {
            (s.start_s, s.end_s) = (s.start_s + o, s.end_s + o);
        }
        for b in &mut self.bouts {
            (b.start_s, b.end_s) = (b.start_s + o, b.end_s + o);
        }
        for b in &mut self.left_out {
            (b.start_s, b.end_s) = (b.start_s + o, b.end_s + o);
        }
        for p in &mut self.trace {
            p[0] += o;
        }
        self.time_origin_s = 0.0;
        self
    }
}

/// The pelvis's motion as the event detector and the estimator read it.
pub fn motion(e: &Estimate) -> (MotionSample, PelvisSample) {
    let q = quat::to_array(&e.q);
    let yaw_rate = gait_events::yaw_rate(q, [e.gyr.x, e.gyr.y, e.gyr.z]);
    let a = [e.earth_acc.x, e.earth_acc.y, e.earth_acc.z];
    let (roll, pitch, yaw) = quat::euler_zyx(&e.q);
    (
        MotionSample {
            t_s: e.t_s,
            vertical_acc_mps2: e.earth_acc.z,
            yaw_rate_radps: yaw_rate,
            horizontal_acc_mps2: gait_events::horizontal_in_sensor(q, a),
            up_in_sensor: gait_events::up_in_sensor(q),
        },
        PelvisSample {
            t_s: e.t_s,
            vertical_acc_mps2: e.earth_acc.z,
            yaw_rate_radps: yaw_rate,
            angles_deg: [roll.to_degrees(), pitch.to_degrees(), yaw.to_degrees()],
            up_in_sensor: gait_events::up_in_sensor(q),
        },
    )
}

/// The three operators chained: each orientation estimate feeds the event detector and the
/// parameter estimator, each contact the estimator, as the nodes are wired on the bus.
pub struct Pipeline {
    orientation: OrientationEstimator,
    detector: EventDetector,
    estimator: ParameterEstimator,
    pub analysis: Analysis,
    keep_trace: bool,
    /// Reused buffers of the operators' outputs (no allocation per sample).
    estimates: Vec<Estimate>,
    detections: Vec<Detection>,
    outputs: Vec<Output>,
}

impl Pipeline {
    pub fn new(config: &AnalysisConfig) -> Self {
        Pipeline {
            orientation: OrientationEstimator::new(config.orientation.clone()),
            detector: EventDetector::new(config.detector),
            estimator: ParameterEstimator::new(config.parameters),
            analysis: Analysis::default(),
            keep_trace: false,
            estimates: Vec::new(),
            detections: Vec::new(),
            outputs: Vec::new(),
        }
    }

    /// Keeps the vertical acceleration of every sample in `Analysis::trace`.
    pub fn keep_trace(mut self) -> Self {
        self.keep_trace = true;
        self
    }

    /// The event detector of the live node's early contacts in place of the final one.
    pub fn with_early_contacts(mut self, params: &DetectorParams) -> Self {
        self.detector = gait_events::early::detector(params);
        self
    }

    /// A sample as [`gait_io::stream_input`] reads it: the first one also tells the detector the
    /// recording's clock and whether the axes are the body's, as the live node learns them
    /// from its first message.
    pub fn push_input(&mut self, s: gait_io::InputSample) {
        if self.analysis.samples == 0 {
            // The detector's hops on the recording's clock (EventDetector::align_hops).
            if let Some(ns) = s.stamp_ns {
                self.detector.align_hops(ns);
            }
            if s.body_axes {
                self.detector.use_body_axes();
                self.analysis.body_axes = true;
            }
        }
        self.push(s.imu);
    }

    pub fn push(&mut self, s: ImuSample) {
        self.analysis.samples += 1;
        self.analysis.duration_s = s.t_s;
        let mut estimates = std::mem::take(&mut self.estimates);
        Operator::push(&mut self.orientation, s, &mut estimates);
        self.feed(&mut estimates);
        self.estimates = estimates;
    }

    fn feed(&mut self, estimates: &mut Vec<Estimate>) {
        let mut detections = std::mem::take(&mut self.detections);
        for e in estimates.drain(..) {
            let (m, p) = motion(&e);
            if self.keep_trace {
                self.analysis.trace.push([m.t_s, m.vertical_acc_mps2]);
            }
            self.estimate(EstimatorInput::Sample(p));
            Operator::push(&mut self.detector, m, &mut detections);
            self.detected(&mut detections);
        }
        self.detections = detections;
    }

    fn detected(&mut self, detections: &mut Vec<Detection>) {
        for d in detections.drain(..) {
            match d {
                Detection::Event(e) => {
                    self.analysis.events.push(e);
                    self.estimate(EstimatorInput::Event(e));
                }
                Detection::Turn(t) => self.analysis.turns.push(t),
            }
        }
    }

    fn estimate(&mut self, input: EstimatorInput) {
        let mut outputs = std::mem::take(&mut self.outputs);
        Operator::push(&mut self.estimator, input, &mut outputs);
        self.collect(&mut outputs);
        self.outputs = outputs;
    }

    fn collect(&mut self, outputs: &mut Vec<Output>) {
        for o in outputs.drain(..) {
            match o {
                Output::Step(s) => self.analysis.steps.push(s),
                Output::Stride(s) => self.analysis.strides.push(s),
                Output::Bout(b) => self.analysis.bouts.push(b),
                Output::LeftOut(b) => self.analysis.left_out.push(b),
            }
        }
    }

    pub fn finish(mut self) -> Analysis {
        let mut estimates = Vec::new();
        Operator::finish(&mut self.orientation, &mut estimates);
        self.feed(&mut estimates);
        let mut detections = Vec::new();
        Operator::finish(&mut self.detector, &mut detections);
        self.detected(&mut detections);
        let mut outputs = Vec::new();
        Operator::finish(&mut self.estimator, &mut outputs);
        self.collect(&mut outputs);
        self.analysis.detector = self.detector.counters;
        self.analysis.side_sign = self.detector.side_sign();
        self.analysis.estimator = self.estimator.counters;
        self.analysis
    }
}

pub fn analyze(config: &AnalysisConfig, samples: &[ImuSample]) -> Analysis {
    let mut p = Pipeline::new(config);
    for s in samples {
        p.push(*s);
    }
    p.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use gait_model::Side;

    /// A trial of the shared data (`None`, with a SKIPPED line, when they are not beside the
    /// repository; in CI, where they must be, a failure).
    fn shared_trial(name: &str) -> Option<Vec<ImuSample>> {
        let path = gait_testdata::shared_data(name)?;
        let input = gait_io::read_input(&path, &gait_io::ReadOptions::default()).unwrap();
        Some(input.samples)
    }

    /// The orientation estimates of `samples` with `gait analyze`'s defaults, no axes.
    fn default_estimates(samples: &[ImuSample]) -> Vec<Estimate> {
        #[derive(clap::Parser)]
        struct Command {
            #[command(flatten)]
            options: crate::analyze::AnalysisOptions,
        }
        let options = <Command as clap::Parser>::parse_from(["gait-analyze"]).options;
        let config = crate::analyze::config(&options).unwrap();
        crate::orientation::estimate(&config.orientation, samples)
    }

    /// The initial contacts (time, side, confidence) of the detector on `estimates`, the yaw
    /// rate's sign turned over when `yaw_sign` is −1, and how many sides went against the
    /// yaw rule.
    fn contacts(estimates: &[Estimate], yaw_sign: f64) -> (Vec<(f64, Side, f64)>, u64, SideSign) {
        contacts_with(DetectorParams::default(), estimates, yaw_sign)
    }

    fn contacts_with(
        params: DetectorParams,
        estimates: &[Estimate],
        yaw_sign: f64,
    ) -> (Vec<(f64, Side, f64)>, u64, SideSign) {
        let mut detector = EventDetector::new(params);
        let mut out = Vec::new();
        for e in estimates {
            let (mut m, _) = motion(e);
            m.yaw_rate_radps *= yaw_sign;
            detector.push_into(m, &mut out);
        }
        out.extend(detector.finish());
        let ics = out
            .into_iter()
            .filter_map(|d| match d {
                Detection::Event(e) if e.kind == gait_model::EventKind::InitialContact => {
                    Some((e.t_s, e.side, e.side_confidence))
                }
                _ => None,
            })
            .collect();
        (
            ics,
            detector.counters.sides_against_yaw_rule,
            detector.side_sign(),
        )
    }

    /// A U-turn's steps are irregular and break the step periodicity that says walking: the
    /// clubfoot patient's walk (ipol-patients) lost three of the seven contacts of its U-turn
    /// to it. Walking through the turn finds every one of them against the foot sensors'
    /// reference, and no contact the reference does not have.
    #[test]
    fn the_u_turns_steps_are_found() {
        let trial = "ipol-patients/CLUBFOOT-POSTOP";
        let Some(samples) = shared_trial(&format!("{trial}.imu.csv")) else {
            return;
        };
        let reference = gait_testdata::shared_data(&format!("{trial}.reference.json")).unwrap();
        let reference: serde_json::Value =
            serde_json::from_slice(&std::fs::read(reference).unwrap()).unwrap();
        let turn = &reference["trial"]["uturn_s"];
        let (from, to) = (turn[0].as_f64().unwrap(), turn[1].as_f64().unwrap());
        let truth: Vec<f64> =
            reference["systems"]["FootIMU"]["walking_bouts"][0]["initial_contacts"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|c| c["t_s"].as_f64())
                .collect();
        let in_turn: Vec<f64> = truth
            .iter()
            .copied()
            .filter(|t| (from..=to).contains(t))
            .collect();
        assert!(in_turn.len() >= 5, "{in_turn:?}");
        let estimates = default_estimates(&samples);
        let found = |params| {
            let (contacts, ..) = contacts_with(params, &estimates, 1.0);
            let found = in_turn
                .iter()
                .filter(|t| contacts.iter().any(|c| (c.0 - *t).abs() <= 0.1))
                .count();
            (found, contacts)
        };
        let (periodic_only, _) = found(DetectorParams {
            turn_continuation_steps: 0.0,
            ..DetectorParams::default()
        });
        let (through, contacts) = found(DetectorParams::default());
        eprintln!(
            "{trial}: the U-turn's {} contacts, {periodic_only} found by the periodicity alone, {through} walking through the turn",
            in_turn.len()
        );
        assert!(periodic_only < in_turn.len());
        assert_eq!(through, in_turn.len(), "{in_turn:?} {contacts:?}");
        for c in &contacts {
            assert!(
                truth.iter().any(|t| (c.0 - t).abs() <= 0.25),
                "an extra contact at {} s",
                c.0
            );
        }
    }

    /// Three of the 19 adults of issue 22's check yaw their pelvis against McCamley's rule, and
    /// the yaw rule then reverses all their sides. Such a person is made here from real walks by
    /// turning the yaw rate's sign over at the detector's input (the sway and the pendulum as
    /// recorded, no axes given): the sides stay the walk's — the pendulum's forward outweighs
    /// the yaw rule — but are less sure. Before the pendulum cue every side was reversed.
    #[test]
    fn the_sides_hold_for_a_pelvis_that_yaws_the_other_way() {
        for trial in [
            "mobgap-lab/HA-001_Test11_Trial1.imu.csv",
            "mobgap-lab/MS-001_Test11_Trial1.imu.csv",
            "ipol-patients/CLUBFOOT-POSTOP.imu.csv",
            "ipol-patients/MS-EDSS6.imu.csv",
        ] {
            let Some(samples) = shared_trial(trial) else {
                return;
            };
            let estimates = default_estimates(&samples);
            let (recorded, against_recorded, sign_recorded) = contacts(&estimates, 1.0);
            let (reversed, against_reversed, sign_reversed) = contacts(&estimates, -1.0);
            // The session's sign: the pendulum agrees with the yaw rule as recorded, and says
            // the reversed rule's right is left.
            assert!(
                sign_recorded.pendulum_z > 2.0 && !sign_recorded.against_yaw_rule,
                "{trial}: {sign_recorded:?}"
            );
            assert!(
                sign_reversed.pendulum_z < -2.0 && sign_reversed.against_yaw_rule,
                "{trial}: {sign_reversed:?}"
            );
            assert_eq!(
                recorded.len(),
                reversed.len(),
                "{trial}: the contacts change"
            );
            assert!(recorded.len() > 40, "{trial}: {} contacts", recorded.len());
            let same = recorded
                .iter()
                .zip(&reversed)
                .filter(|(a, b)| a.1 == b.1)
                .count() as f64
                / recorded.len() as f64;
            assert!(same >= 0.9, "{trial}: {same:.2} of the sides stay");
            assert_eq!(
                against_recorded, 0,
                "{trial}: the yaw rule holds as recorded"
            );
            assert!(against_reversed > 0, "{trial}");
            let median = |c: &[(f64, Side, f64)]| {
                let mut v: Vec<f64> = c.iter().map(|c| c.2).collect();
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            let (sure, unsure) = (median(&recorded), median(&reversed));
            eprintln!(
                "{trial}: {} contacts, {same:.2} of the sides the same with the yaw rate reversed, {against_reversed} decided against the yaw rule; median confidence {sure:.2} / {unsure:.2}",
                recorded.len()
            );
            assert!(
                unsure < sure && unsure < 0.9,
                "{trial}: median confidence {sure:.2} as recorded, {unsure:.2} reversed"
            );
        }
    }
}
