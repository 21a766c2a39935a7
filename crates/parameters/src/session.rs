//! The session's figures over its walking bouts, shared by the parameter-estimator node (its
//! end-of-session table) and `gait analyze`.
use std::collections::BTreeSet;
use std::fmt::Write as _;

use gait_model::Side;

use crate::estimator::{Bout, Stat, Step, Stride};

/// What a session produced.
#[derive(Debug, Clone, Copy)]
pub struct Session<'a> {
    pub steps: &'a [Step],
    pub strides: &'a [Stride],
    pub bouts: &'a [Bout],
    pub turns: usize,
}

#[derive(Debug, Clone, Copy)]
pub struct Summary {
    pub steps: usize,
    pub strides: usize,
    pub walking_s: f64,
    pub cadence: f64,
    pub speed: f64,
    pub stride_length: f64,
    pub step_length: f64,
    pub step_time: f64,
    pub stride_time: f64,
    pub stance_percent: f64,
    pub step_time_cv: f64,
}

impl<'a> Session<'a> {
    /// Over every step and stride of the reported bouts.
    /// The steps and strides of the reported bouts in steady state: each bout's first and last step
    /// (gait initiation and termination) left out, as in the bouts' own summaries.
    pub fn steady(&self) -> (Vec<&'a Step>, Vec<&'a Stride>) {
        let a = *self;
        let mut steps = Vec::new();
        let mut strides = Vec::new();
        for b in a.bouts {
            let mine: Vec<&Step> = a.steps.iter().filter(|s| s.bout == b.index).collect();
            let inner: Vec<&Step> = if mine.len() >= 4 {
                mine[1..mine.len() - 1].to_vec()
            } else {
                mine
            };
            let (Some(first), Some(last)) = (inner.first(), inner.last()) else {
                continue;
            };
            let (from, to) = (first.start_s, last.end_s);
            strides.extend(
                a.strides
                    .iter()
                    .filter(|s| s.bout == b.index && s.start_s >= from && s.end_s <= to),
            );
            steps.extend(inner);
        }
        (steps, strides)
    }

    /// Steps of the reported bouts.
    pub fn reported_steps(&self) -> usize {
        let a = *self;
        let bouts: BTreeSet<u64> = a.bouts.iter().map(|b| b.index).collect();
        a.steps.iter().filter(|s| bouts.contains(&s.bout)).count()
    }

    /// Over the steady-state steps and strides of every reported bout.
    pub fn summary(&self) -> Summary {
        let a = *self;
        let (steps, strides) = self.steady();
        let step_time = Stat::of(steps.iter().map(|s| s.duration_s));
        let stride_length = Stat::of(strides.iter().map(|s| s.length_m)).mean;
        let stride_time = Stat::of(strides.iter().map(|s| s.duration_s)).mean;
        Summary {
            steps: steps.len(),
            strides: strides.len(),
            // A fold from +0.0: an empty f64 sum is −0.0 ("-0.0 s walking").
            walking_s: a.bouts.iter().fold(0.0, |s, b| s + (b.end_s - b.start_s)),
            cadence: 60.0 / step_time.mean,
            speed: crate::estimator::speed_over(strides.iter().map(|s| (s.length_m, s.duration_s))),
            stride_length,
            step_length: Stat::of(steps.iter().map(|s| s.length_m)).mean,
            step_time: step_time.mean,
            stride_time,
            stance_percent: Stat::of(
                strides
                    .iter()
                    .filter_map(|s| s.stance_s.map(|x| 100.0 * x / s.duration_s)),
            )
            .mean,
            step_time_cv: 100.0 * step_time.sd / step_time.mean,
        }
    }

    /// The thesis's table 4.3 in words: the session's parameters, left and right.
    pub fn table(&self) -> String {
        let mut totals = SessionTotals::default();
        for b in self.bouts {
            let steps: Vec<Step> = self
                .steps
                .iter()
                .filter(|s| s.bout == b.index)
                .copied()
                .collect();
            let strides: Vec<Stride> = self
                .strides
                .iter()
                .filter(|s| s.bout == b.index)
                .copied()
                .collect();
            totals.add_bout(b, &steps, &strides);
        }
        totals.turns = self.turns;
        totals.table()
    }
}

/// A running mean and standard deviation (Welford), of the finite values given.
#[derive(Debug, Clone, Copy, Default)]
struct Running {
    n: usize,
    mean: f64,
    m2: f64,
}

impl Running {
    fn add(&mut self, x: f64) {
        if !x.is_finite() {
            return;
        }
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    /// As [`Stat::of`] the same values.
    fn stat(&self) -> Stat {
        match self.n {
            0 => Stat {
                mean: f64::NAN,
                sd: f64::NAN,
                count: 0,
            },
            n => Stat {
                mean: self.mean,
                sd: if n > 1 {
                    (self.m2 / (n - 1) as f64).sqrt()
                } else {
                    0.0
                },
                count: n,
            },
        }
    }
}

/// The session's table kept as running sums, bout by bout, so that a node running for days keeps
/// none of its steps (the parameter-estimator node); [`Session::table`] is the same table of the
/// steps held.
#[derive(Debug, Clone, Default)]
pub struct SessionTotals {
    bouts: usize,
    reported_steps: usize,
    walking_s: f64,
    pub turns: usize,
    steps: Running,
    strides: usize,
    /// Per side (left, right): step length, step time; stride length, time, stance, swing,
    /// double support.
    by_side: [[Running; 7]; 2],
    stride_length: Running,
    stance_percent: Running,
    distance_m: f64,
    distance_time_s: f64,
}

impl SessionTotals {
    /// Bouts added.
    pub fn bouts(&self) -> usize {
        self.bouts
    }

    /// A reported bout with its steps and strides (those of other bouts are ignored): its
    /// steady-state steps and strides are summed as [`Session::steady`] chooses them.
    pub fn add_bout(&mut self, bout: &Bout, steps: &[Step], strides: &[Stride]) {
        let one = Session {
            steps,
            strides,
            bouts: std::slice::from_ref(bout),
            turns: 0,
        };
        self.bouts += 1;
        self.reported_steps += one.reported_steps();
        self.walking_s += bout.end_s - bout.start_s;
        let (steady_steps, steady_strides) = one.steady();
        let side = |s: Side| match s {
            Side::Left => Some(0),
            Side::Right => Some(1),
            Side::Unknown => None,
        };
        for st in steady_steps {
            self.steps.add(st.duration_s);
            if let Some(k) = side(st.side) {
                self.by_side[k][0].add(st.length_m);
                self.by_side[k][1].add(st.duration_s);
            }
        }
        for st in steady_strides {
            self.strides += 1;
            self.stride_length.add(st.length_m);
            if let Some(x) = st.stance_s {
                self.stance_percent.add(100.0 * x / st.duration_s);
            }
            if st.length_m.is_finite() {
                self.distance_m += st.length_m;
                self.distance_time_s += st.duration_s;
            }
            if let Some(k) = side(st.side) {
                let row = &mut self.by_side[k];
                row[2].add(st.length_m);
                row[3].add(st.duration_s);
                for (i, v) in [(4, st.stance_s), (5, st.swing_s), (6, st.double_support_s)] {
                    if let Some(v) = v {
                        row[i].add(v);
                    }
                }
            }
        }
    }

    /// The thesis's table 4.3 in words: the session's parameters, left and right.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let step_time = self.steps.stat();
        let stance_percent = self.stance_percent.stat().mean;
        let fmt = |st: Stat, p: usize| {
            if st.count == 0 {
                "—".to_owned()
            } else {
                format!("{:.p$} ± {:.p$}", st.mean, st.sd)
            }
        };
        let _ = writeln!(
            s,
            "{} walking bout(s), {} steps, {:.1} s walking, {} turn(s); figures over the {} steps and {} strides in steady state (each bout's first and last step left out)",
            self.bouts,
            self.reported_steps,
            self.walking_s,
            self.turns,
            step_time.count,
            self.strides,
        );
        let _ = writeln!(s, "{:<28} {:>18} {:>18}", "parameter", "left", "right");
        let rows = [
            ("step length (m)", 2),
            ("step time (s)", 3),
            ("stride length (m)", 2),
            ("stride time (s)", 3),
            ("stance (s)", 3),
            ("swing (s)", 3),
            ("double support (s)", 3),
        ];
        for (i, (name, p)) in rows.into_iter().enumerate() {
            let (l, r) = (
                fmt(self.by_side[0][i].stat(), p),
                fmt(self.by_side[1][i].stat(), p),
            );
            let _ = writeln!(s, "{name:<28} {l:>18} {r:>18}");
        }
        let f = |v: f64, p: usize| {
            if v.is_finite() {
                format!("{v:.p$}")
            } else {
                "—".to_owned()
            }
        };
        let _ = writeln!(
            s,
            "cadence {} steps/min, walking speed {} m/s, stride length {} m, stance {} % / swing {} % of the cycle, step-time CV {} %",
            f(60.0 / step_time.mean, 1),
            f(self.distance_m / self.distance_time_s, 2),
            f(self.stride_length.stat().mean, 2),
            f(stance_percent, 1),
            f(100.0 - stance_percent, 1),
            f(100.0 * step_time.sd / step_time.mean, 1)
        );
        s
    }
}
