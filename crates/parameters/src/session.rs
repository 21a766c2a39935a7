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
        let a = *self;
        let mut s = String::new();
        let (steps, strides) = self.steady();
        let sum = self.summary();
        let side_stat = |side: Side, f: &dyn Fn(&Step) -> f64| {
            Stat::of(steps.iter().filter(|s| s.side == side).map(|s| f(s)))
        };
        let stride_stat = |side: Side, f: &dyn Fn(&Stride) -> Option<f64>| {
            Stat::of(
                strides
                    .iter()
                    .filter(|s| s.side == side)
                    .filter_map(|s| f(s)),
            )
        };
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
            a.bouts.len(),
            self.reported_steps(),
            sum.walking_s,
            a.turns,
            sum.steps,
            sum.strides,
        );
        let _ = writeln!(s, "{:<28} {:>18} {:>18}", "parameter", "left", "right");
        let row = |s: &mut String, name: &str, l: String, r: String| {
            let _ = writeln!(s, "{name:<28} {l:>18} {r:>18}");
        };
        row(
            &mut s,
            "step length (m)",
            fmt(side_stat(Side::Left, &|x| x.length_m), 2),
            fmt(side_stat(Side::Right, &|x| x.length_m), 2),
        );
        row(
            &mut s,
            "step time (s)",
            fmt(side_stat(Side::Left, &|x| x.duration_s), 3),
            fmt(side_stat(Side::Right, &|x| x.duration_s), 3),
        );
        row(
            &mut s,
            "stride length (m)",
            fmt(stride_stat(Side::Left, &|x| Some(x.length_m)), 2),
            fmt(stride_stat(Side::Right, &|x| Some(x.length_m)), 2),
        );
        row(
            &mut s,
            "stride time (s)",
            fmt(stride_stat(Side::Left, &|x| Some(x.duration_s)), 3),
            fmt(stride_stat(Side::Right, &|x| Some(x.duration_s)), 3),
        );
        row(
            &mut s,
            "stance (s)",
            fmt(stride_stat(Side::Left, &|x| x.stance_s), 3),
            fmt(stride_stat(Side::Right, &|x| x.stance_s), 3),
        );
        row(
            &mut s,
            "swing (s)",
            fmt(stride_stat(Side::Left, &|x| x.swing_s), 3),
            fmt(stride_stat(Side::Right, &|x| x.swing_s), 3),
        );
        row(
            &mut s,
            "double support (s)",
            fmt(stride_stat(Side::Left, &|x| x.double_support_s), 3),
            fmt(stride_stat(Side::Right, &|x| x.double_support_s), 3),
        );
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
            f(sum.cadence, 1),
            f(sum.speed, 2),
            f(sum.stride_length, 2),
            f(sum.stance_percent, 1),
            f(100.0 - sum.stance_percent, 1),
            f(sum.step_time_cv, 1)
        );
        s
    }
}
