//! The pelvis angles over the gait cycle: each stride's obliquity, tilt and rotation resampled
//! to 0–100 % and averaged per foot.
use std::collections::VecDeque;

use gait_model::{Curve, Side, Stat, Step, Stride};

use crate::bout::between;
use crate::estimator::PelvisSample;

pub fn cycle_curves(
    samples: &VecDeque<PelvisSample>,
    steps: &[Step],
    strides: &[Stride],
) -> Vec<Curve> {
    [Side::Left, Side::Right]
        .into_iter()
        .flat_map(|side| {
            let strides: Vec<&Stride> = strides
                .iter()
                .filter(|s| s.side == side)
                .filter(|s| steps.first().is_some_and(|f| s.start_s > f.start_s))
                .collect();
            side_curves(samples, side, &strides)
        })
        .collect()
}

fn side_curves(samples: &VecDeque<PelvisSample>, side: Side, strides: &[&Stride]) -> Vec<Curve> {
    let names = ["obliquity", "tilt", "rotation"];
    let mut cycles: Vec<[Vec<f64>; 3]> = Vec::new();
    for s in strides {
        let within: Vec<&PelvisSample> = between(samples, s.start_s, s.end_s).collect();
        if within.len() < 10 {
            continue;
        }
        let mut curves: [Vec<f64>; 3] = Default::default();
        for (k, curve) in curves.iter_mut().enumerate() {
            // Unwrap the angle so a heading near ±180° does not jump.
            let mut values: Vec<f64> = Vec::with_capacity(within.len());
            for x in &within {
                let mut v = x.angles_deg[k];
                if let Some(prev) = values.last() {
                    while v - prev > 180.0 {
                        v -= 360.0;
                    }
                    while v - prev < -180.0 {
                        v += 360.0;
                    }
                }
                values.push(v);
            }
            *curve = (0..=100)
                .map(|pct| {
                    let t = s.start_s + (s.end_s - s.start_s) * pct as f64 / 100.0;
                    interpolate(&within, &values, t)
                })
                .collect();
            if k == 2 {
                // Rotation about the stride's own heading: a cycle ends where it began, so
                // the line from 0 % to 100 % is the walk turning (a curve, a turn), not the
                // pelvis rotating; without it, then about the mean.
                let (first, last) = (curve[0], curve[100]);
                for (i, v) in curve.iter_mut().enumerate() {
                    *v -= first + (last - first) * i as f64 / 100.0;
                }
                let mean = curve.iter().sum::<f64>() / curve.len() as f64;
                for v in curve.iter_mut() {
                    *v -= mean;
                }
            }
        }
        cycles.push(curves);
    }
    (0..3)
        .map(|k| {
            let (mean, sd) = (0..=100)
                .map(|i| {
                    let st = Stat::of(cycles.iter().map(|c| c[k][i]));
                    (st.mean, st.sd)
                })
                .unzip();
            Curve {
                angle: names[k],
                side,
                mean_deg: mean,
                sd_deg: sd,
                cycles: cycles.len(),
            }
        })
        .collect()
}

fn interpolate(samples: &[&PelvisSample], values: &[f64], t: f64) -> f64 {
    let i = samples.partition_point(|s| s.t_s < t);
    if i == 0 {
        return values[0];
    }
    if i >= samples.len() {
        return values[values.len() - 1];
    }
    let (a, b) = (samples[i - 1].t_s, samples[i].t_s);
    let w = if b > a { (t - a) / (b - a) } else { 0.0 };
    values[i - 1] + w * (values[i] - values[i - 1])
}
