//! What the gait analysis finds: contacts, turns, steps, strides and walking bouts. Times are
//! seconds from the input's first sample.

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    InitialContact,
    FinalContact,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    Left,
    Right,
    Unknown,
}

impl Side {
    pub fn opposite(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
            Side::Unknown => Side::Unknown,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GaitEvent {
    pub t_s: f64,
    #[serde(rename = "type")]
    pub kind: EventKind,
    pub side: Side,
    pub bout: u64,
    pub index: u64,
    /// Step period (s) the detector was using around this event.
    pub step_period_s: f64,
    /// Time (of the samples) at which the event was decided.
    pub decided_at_s: f64,
    /// Share of the side vote's weight that went to `side` (0.5–1; 0 while undecided): a
    /// contact outvoted by its neighbours, or whose neighbours disagree, comes out near 0.5.
    pub side_confidence: f64,
    /// Where the parameter estimator divides the steps (the pendulum's excursion is integrated
    /// between two of these): the contact's smoothed onset, at the same phase of every step.
    /// `t_s` itself is the impact's sharper onset where that was found, else the same time.
    pub boundary_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Turn {
    pub index: u64,
    pub start_s: f64,
    pub end_s: f64,
    /// Signed angle about the vertical, degrees (positive = to the left).
    pub angle_deg: f64,
    pub peak_rate_dps: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Step {
    pub index: u64,
    pub bout: u64,
    /// Side of the contact that ends the step (the leading foot).
    pub side: Side,
    pub start_s: f64,
    pub end_s: f64,
    pub duration_s: f64,
    pub length_m: f64,
    pub excursion_m: f64,
    /// Change of the pelvis's heading over the step (yaw rate integrated), degrees, left positive.
    pub heading_change_deg: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stride {
    pub index: u64,
    pub bout: u64,
    pub side: Side,
    pub start_s: f64,
    pub end_s: f64,
    pub length_m: f64,
    pub duration_s: f64,
    pub speed_mps: f64,
    pub stance_s: Option<f64>,
    pub swing_s: Option<f64>,
    pub double_support_s: Option<f64>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Stat {
    pub mean: f64,
    pub sd: f64,
    pub count: usize,
}

impl Stat {
    pub fn of(values: impl IntoIterator<Item = f64>) -> Stat {
        let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return Stat {
                mean: f64::NAN,
                sd: f64::NAN,
                count: 0,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Stat { mean, sd, count: n }
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Curve {
    pub angle: &'static str,
    /// The foot whose initial contact starts the cycle (0 % and 100 %).
    pub side: Side,
    pub mean_deg: Vec<f64>,
    pub sd_deg: Vec<f64>,
    pub cycles: usize,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Bout {
    pub index: u64,
    pub start_s: f64,
    pub end_s: f64,
    pub n_steps: usize,
    pub n_strides: usize,
    pub cadence_steps_per_min: f64,
    pub walking_speed_mps: f64,
    pub stride_length_m: Stat,
    pub step_length_m: Stat,
    pub step_time_s: Stat,
    pub stride_time_s: Stat,
    pub stance_s: Stat,
    pub swing_s: Stat,
    pub stance_percent: Stat,
    pub double_support_s: Stat,
    pub step_time_cv_percent: f64,
    /// 100·|L − R| / ((L + R)/2) of the mean step time and step length.
    pub step_time_asymmetry_percent: f64,
    pub step_length_asymmetry_percent: f64,
    pub pelvis: Vec<Curve>,
}

/// Why a run of contacts makes no reported walking bout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LeftOutReason {
    /// Fewer steps than a bout needs.
    TooFewSteps,
    /// The sensor kept tilting: handled, not worn while walking.
    UnsteadyPosture,
    /// The pelvis rose more than a walking step can.
    ImplausibleExcursion,
}

/// A run of contacts the parameter estimator did not report as a walking bout, and why.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LeftOutBout {
    pub index: u64,
    pub start_s: f64,
    pub end_s: f64,
    pub n_steps: usize,
    pub reason: LeftOutReason,
}
