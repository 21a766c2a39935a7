//! A bout's figures and whether it is walking: speed over its steps, the sensor's posture from
//! stride to stride, its steady-state steps.

use gait_model::Stride;

use crate::estimator::PelvisSample;

/// Distance over time of the (length, duration) pieces — steps or strides — that have a length:
/// one without (lost samples) leaves out its time too. NaN when none has.
pub fn speed_over(pieces: impl IntoIterator<Item = (f64, f64)>) -> f64 {
    let (distance, time) = pieces
        .into_iter()
        .filter(|(length, _)| length.is_finite())
        .fold((0.0, 0.0), |(d, t), (length, duration)| {
            (d + length, t + duration)
        });
    distance / time
}

/// How much the sensor's tilt changes from one stride to the next: the median over consecutive
/// strides of the angle (degrees) between their mean vertical in the sensor frame. A whole
/// stride averages out the pelvis's own oscillation, so a worn sensor gives a few degrees.
/// 0 with fewer than two strides (nothing to compare).
pub fn posture_change_deg(
    samples: &std::collections::VecDeque<PelvisSample>,
    strides: &[Stride],
) -> f64 {
    let mean_up = |s: &Stride| {
        let mut m = [0.0; 3];
        for p in between(samples, s.start_s, s.end_s) {
            for (a, v) in m.iter_mut().zip(p.up_in_sensor) {
                *a += v;
            }
        }
        m
    };
    // Each stride against the one that starts where it ends (strides overlap by a step).
    let mut angles: Vec<f64> = strides
        .iter()
        .filter_map(|a| {
            let b = strides.iter().find(|b| b.start_s == a.end_s)?;
            let (u, v) = (mean_up(a), mean_up(b));
            let dot: f64 = u.iter().zip(&v).map(|(x, y)| x * y).sum();
            let norm = |w: &[f64; 3]| w.iter().map(|x| x * x).sum::<f64>().sqrt();
            let cos = dot / (norm(&u) * norm(&v));
            cos.is_finite()
                .then(|| cos.clamp(-1.0, 1.0).acos().to_degrees())
        })
        .collect();
    if angles.is_empty() {
        return 0.0;
    }
    angles.sort_by(f64::total_cmp);
    angles[angles.len() / 2]
}

/// A bout's steps in steady state: without its first and last step (gait initiation and
/// termination) when it has four or more.
pub fn steady<T>(steps: &[T]) -> &[T] {
    if steps.len() >= 4 {
        &steps[1..steps.len() - 1]
    } else {
        steps
    }
}

/// The samples from `from` to `to` (inclusive) of a time-ordered buffer.
pub(crate) fn between(
    samples: &std::collections::VecDeque<PelvisSample>,
    from: f64,
    to: f64,
) -> impl Iterator<Item = &PelvisSample> {
    let first = samples.partition_point(|s| s.t_s < from);
    samples.range(first..).take_while(move |s| s.t_s <= to)
}
