//! Signal helpers of the detector: Gaussian smoothing (the CWT of McCamley et al. 2012 with a
//! gaus1 wavelet is the derivative of a Gaussian smoothing: scale a ↔ σ = a / (√2 · fs)),
//! derivatives, and normalised autocorrelation.

/// Gaussian-smoothed copy of `x` with σ in samples; near the ends the kernel is renormalised
/// over the samples that exist (no padding artefacts).
pub fn gaussian(x: &[f64], sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 || x.is_empty() {
        return x.to_vec();
    }
    let half = (4.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-half..=half)
        .map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let n = x.len() as isize;
    (0..n)
        .map(|i| {
            let (mut sum, mut weight) = (0.0, 0.0);
            for (j, w) in (i - half..=i + half).zip(&kernel) {
                if (0..n).contains(&j) {
                    sum += w * x[j as usize];
                    weight += w;
                }
            }
            sum / weight
        })
        .collect()
}

/// One value of [`gaussian`]: the smoothed `x` at index `i` (the same arithmetic).
pub fn gaussian_at(x: &[f64], sigma: f64, i: usize) -> f64 {
    if sigma <= 0.0 || x.is_empty() {
        return x.get(i).copied().unwrap_or(f64::NAN);
    }
    let half = (4.0 * sigma).ceil() as isize;
    let (n, i) = (x.len() as isize, i as isize);
    let (mut sum, mut weight) = (0.0, 0.0);
    for k in -half..=half {
        let j = i + k;
        if (0..n).contains(&j) {
            let w = (-(k * k) as f64 / (2.0 * sigma * sigma)).exp();
            sum += w * x[j as usize];
            weight += w;
        }
    }
    sum / weight
}

/// Central-difference derivative per sample (one-sided at the ends).
pub fn derivative(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|i| match (i.checked_sub(1), (i + 1 < n).then_some(i + 1)) {
            (Some(a), Some(b)) => (x[b] - x[a]) / 2.0,
            (None, Some(b)) => x[b] - x[i],
            (Some(a), None) => x[i] - x[a],
            (None, None) => 0.0,
        })
        .collect()
}

pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}

pub fn std(x: &[f64]) -> f64 {
    let m = mean(x);
    if x.len() < 2 {
        return 0.0;
    }
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// The period (lag, samples) of `x` within `lags` and its normalised autocorrelation: the
/// shortest lag that is a local maximum within 80 % of the best one (a step, not a stride, when
/// the two feet differ).
pub fn dominant_period(x: &[f64], lags: std::ops::RangeInclusive<usize>) -> Option<(usize, f64)> {
    let m = mean(x);
    let d: Vec<f64> = x.iter().map(|v| v - m).collect();
    let energy: f64 = d.iter().map(|v| v * v).sum();
    if energy <= 0.0 {
        return None;
    }
    let (lo, hi) = (
        (*lags.start()).max(1),
        (*lags.end()).min(d.len().saturating_sub(2)),
    );
    if lo + 2 > hi {
        return None;
    }
    let r: Vec<f64> = (lo - 1..=hi + 1)
        .map(|lag| {
            d[..d.len() - lag]
                .iter()
                .zip(&d[lag..])
                .map(|(a, b)| a * b)
                .sum::<f64>()
                / energy
                * d.len() as f64
                / (d.len() - lag) as f64
        })
        .collect();
    let best = r[1..r.len() - 1].iter().copied().fold(f64::MIN, f64::max);
    (1..r.len() - 1)
        .find(|&i| r[i] >= r[i - 1] && r[i] >= r[i + 1] && r[i] >= 0.8 * best)
        .map(|i| (lo - 1 + i, r[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_keeps_constants_and_smooths_noise() {
        assert!(
            gaussian(&[2.0; 50], 3.0)
                .iter()
                .all(|v| (v - 2.0).abs() < 1e-12)
        );
        let alternating: Vec<f64> = (0..100)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let s = gaussian(&alternating, 3.0);
        assert!(s[10..90].iter().all(|v| v.abs() < 1e-3));
    }

    #[test]
    fn period_of_a_sine() {
        let x: Vec<f64> = (0..400)
            .map(|i| (i as f64 * 2.0 * std::f64::consts::PI / 55.0).sin())
            .collect();
        let (lag, r) = dominant_period(&x, 30..=120).unwrap();
        assert_eq!(lag, 55);
        assert!(r > 0.9);
    }
}
