//! A step's length from the pelvis's motion: the inverted pendulum (Zijlstra & Hof 2003) on the
//! vertical excursion of the pelvis over the step, stretched by an exponent about a typical
//! excursion and shortened to the chord of a turning step's arc.

use crate::bout::between;
use crate::estimator::{EstimatorParams, PelvisSample};

/// The excursion at which the exponent leaves the pendulum's step length unchanged (a typical
/// adult's 3 cm: mobgap-lab's median step is 3.1 cm).
pub const REFERENCE_EXCURSION_M: f64 = 0.03;

/// The inverted pendulum's step length (Zijlstra & Hof 2003) for a pendulum of length `l` whose
/// top rises and falls by `h`: 2·√(2lh − h²).
pub fn pendulum_step(l: f64, h: f64) -> f64 {
    2.0 * (2.0 * l * h - h * h).max(0.0).sqrt()
}

/// A step's length from the pelvis's excursion `h` (m) and heading change (rad) over it.
pub fn step_length(p: &EstimatorParams, h: f64, heading: f64) -> f64 {
    let pendulum = pendulum_step(p.leg_length_m, h);
    let relative = pendulum / pendulum_step(p.leg_length_m, REFERENCE_EXCURSION_M);
    p.step_length_factor * pendulum * relative.powf(p.step_length_exponent - 1.0) * chord(heading)
}

/// Heading change (rad) between two times: the yaw rate integrated (trapezoids).
pub fn heading_change(
    samples: &std::collections::VecDeque<PelvisSample>,
    from: f64,
    to: f64,
) -> f64 {
    let mut angle = 0.0;
    let mut prev: Option<&PelvisSample> = None;
    for s in between(samples, from, to) {
        if let Some(p) = prev {
            angle += 0.5 * (s.yaw_rate_radps + p.yaw_rate_radps) * (s.t_s - p.t_s);
        }
        prev = Some(s);
    }
    angle
}

/// Chord of a unit-length arc turning by `angle` (rad): sin(θ/2)/(θ/2), 1 when straight.
pub fn chord(angle: f64) -> f64 {
    let half = 0.5 * angle.abs().min(std::f64::consts::PI);
    if half < 1e-6 { 1.0 } else { half.sin() / half }
}

/// Vertical excursion (peak to peak, m) of the pelvis between two contacts: the acceleration
/// integrated twice over the step with its net velocity and height change removed.
pub fn excursion(
    samples: &std::collections::VecDeque<PelvisSample>,
    from: f64,
    to: f64,
    max_gap_s: f64,
) -> Option<f64> {
    let within: Vec<&PelvisSample> = between(samples, from, to).collect();
    let (Some(first), Some(last)) = (within.first(), within.last()) else {
        return None;
    };
    let gap_at_an_end = first.t_s - from > max_gap_s || to - last.t_s > max_gap_s;
    if within.len() < 5
        || gap_at_an_end
        || within.windows(2).any(|w| w[1].t_s - w[0].t_s > max_gap_s)
    {
        return None;
    }
    let t: Vec<f64> = within.iter().map(|s| s.t_s - from).collect();
    let a: Vec<f64> = within.iter().map(|s| s.vertical_acc_mps2).collect();
    let integrate = |x: &[f64]| {
        let mut out = vec![0.0; x.len()];
        for i in 1..x.len() {
            out[i] = out[i - 1] + 0.5 * (x[i] + x[i - 1]) * (t[i] - t[i - 1]);
        }
        out
    };
    let detrend = |x: &mut [f64]| {
        let (t0, t1) = (t[0], t[t.len() - 1]);
        let (x0, x1) = (x[0], x[x.len() - 1]);
        for (v, ti) in x.iter_mut().zip(&t) {
            *v -= x0 + (x1 - x0) * (ti - t0) / (t1 - t0);
        }
    };
    let mut v = integrate(&a);
    detrend(&mut v);
    let duration = t[t.len() - 1];
    let mean_v = integrate(&v)[v.len() - 1] / duration;
    for x in &mut v {
        *x -= mean_v;
    }
    let mut d = integrate(&v);
    detrend(&mut d);
    let (lo, hi) = d
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    Some(hi - lo)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exponent_stretches_the_pendulum_about_a_3_cm_excursion() {
        let p = EstimatorParams::default();
        let plain = EstimatorParams {
            step_length_exponent: 1.0,
            ..p
        };
        // At the reference excursion every exponent gives K × the pendulum: 2·√(2·1·0.03 − 0.03²).
        let at = |q: &EstimatorParams, h: f64| step_length(q, h, 0.0);
        let pendulum_3cm = 2.0 * (0.06f64 - 0.0009).sqrt();
        assert!((at(&p, 0.03) - p.step_length_factor * pendulum_3cm).abs() < 1e-12);
        assert!((at(&plain, 0.03) - at(&p, 0.03)).abs() < 1e-12);
        // Above it longer, below it shorter than the plain pendulum; zero stays zero.
        assert!(at(&p, 0.05) > at(&plain, 0.05) && at(&p, 0.015) < at(&plain, 0.015));
        assert_eq!(at(&p, 0.0), 0.0);
        // A turning step is the same chord of it.
        let turning = step_length(&p, 0.05, std::f64::consts::FRAC_PI_2);
        assert!((turning / at(&p, 0.05) - 0.900_316).abs() < 1e-6);
    }

    #[test]
    fn a_turning_step_is_the_chord_of_its_arc() {
        // 90° over a step at a constant 1.5 rad/s: θ = π/2, chord = sin(π/4)/(π/4) = 0.9003.
        let rate = 1.5;
        let duration = std::f64::consts::FRAC_PI_2 / rate;
        let samples: std::collections::VecDeque<PelvisSample> = (0..=100)
            .map(|i| PelvisSample {
                t_s: duration * i as f64 / 100.0,
                vertical_acc_mps2: 0.0,
                yaw_rate_radps: rate,
                angles_deg: [0.0; 3],
                up_in_sensor: [0.0, 0.0, 1.0],
            })
            .collect();
        let theta = heading_change(&samples, 0.0, duration);
        assert!(
            (theta - std::f64::consts::FRAC_PI_2).abs() < 1e-9,
            "{theta}"
        );
        assert!((chord(theta) - 0.900_316).abs() < 1e-6, "{}", chord(theta));
        // Straight, either direction, and a full turn in place (bounded at half a turn).
        assert_eq!(chord(0.0), 1.0);
        assert_eq!(chord(-theta), chord(theta));
        assert!((chord(2.0 * std::f64::consts::TAU) - 2.0 / std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn excursion_of_a_sinusoidal_bounce() {
        // Pelvis height h/2·cos(2π t / T) over one step: acceleration −h/2·(2π/T)²·cos(…).
        let (h, period) = (0.04, 0.55);
        let w = 2.0 * std::f64::consts::PI / period;
        let samples: std::collections::VecDeque<PelvisSample> = (0..=55)
            .map(|i| {
                let t = i as f64 / 100.0;
                PelvisSample {
                    t_s: t,
                    vertical_acc_mps2: -h / 2.0 * w * w * (w * t).cos() + 0.3,
                    yaw_rate_radps: 0.0,
                    angles_deg: [0.0; 3],
                    up_in_sensor: [0.0, 0.0, 1.0],
                }
            })
            .collect();
        let e = excursion(&samples, 0.0, 0.55, 0.1).unwrap();
        assert!((e - h).abs() < 0.002, "{e}");
    }
}
