//! Signal helpers of the detector: Gaussian smoothing (the CWT of McCamley et al. 2012 with a
//! gaus1 wavelet is the derivative of a Gaussian smoothing: scale a ↔ σ = a / (√2 · fs)),
//! derivatives, and normalised autocorrelation.

/// A Gaussian kernel of σ samples over ±⌈4σ⌉, and its sum.
#[derive(Debug)]
pub struct Kernel {
    pub sigma: f64,
    pub half: usize,
    pub weights: Vec<f64>,
    pub total: f64,
}

impl Kernel {
    pub fn new(sigma: f64) -> Kernel {
        let half = (4.0 * sigma).ceil() as isize;
        let weights: Vec<f64> = (-half..=half)
            .map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp())
            .collect();
        let total = weights.iter().sum();
        Kernel {
            sigma,
            half: half as usize,
            weights,
            total,
        }
    }
}

/// The Gaussian kernels a detector uses (a few dozen σ), each built once.
#[derive(Debug, Default)]
pub struct Kernels {
    by_sigma: std::collections::HashMap<u64, std::sync::Arc<Kernel>>,
}

impl Kernels {
    pub fn get(&mut self, sigma: f64) -> std::sync::Arc<Kernel> {
        self.by_sigma
            .entry(sigma.to_bits())
            .or_insert_with(|| std::sync::Arc::new(Kernel::new(sigma)))
            .clone()
    }
}

/// Σ a·b with eight running sums (the compiler vectorises it; a single running sum cannot be).
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 8];
    let mut chunks_a = a.chunks_exact(8);
    let mut chunks_b = b.chunks_exact(8);
    for (x, y) in (&mut chunks_a).zip(&mut chunks_b) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = chunks_a
        .remainder()
        .iter()
        .zip(chunks_b.remainder())
        .map(|(x, y)| x * y)
        .sum();
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7])) + tail
}

/// The Gaussian-smoothed `x` at index `i`; near the ends the kernel is renormalised over the
/// samples that exist (no padding artefacts).
#[inline]
pub fn smooth_at(x: &[f64], k: &Kernel, i: usize) -> f64 {
    let h = k.half;
    if i >= h && i + h < x.len() {
        return dot(&x[i - h..=i + h], &k.weights) / k.total;
    }
    if x.is_empty() {
        return f64::NAN;
    }
    let lo = i.saturating_sub(h);
    let hi = (i + h + 1).min(x.len());
    let w = &k.weights[lo + h - i..hi + h - i];
    dot(&x[lo..hi], w) / w.iter().sum::<f64>()
}

/// The sum of the weights that [`smooth_at`] divides by at index `i` of an array of `n`
/// samples: the kernel's total inside, the part of it over samples that exist near the ends.
fn norm_at(k: &Kernel, n: usize, i: usize) -> f64 {
    let h = k.half;
    if i >= h && i + h < n {
        return k.total;
    }
    let lo = i.saturating_sub(h);
    let hi = (i + h + 1).min(n);
    k.weights[lo + h - i..hi + h - i].iter().sum::<f64>()
}

/// [`smooth_into`] for arrays that are mostly cut by their ends (a detector's short frames,
/// smoothed over and over with a kernel as wide as they are): the renormalising sums, a
/// sequential sum per value, are kept per kernel and array length, so each frame costs its
/// dot products only. The values are [`smooth_at`]'s to the bit.
#[derive(Debug, Default)]
pub struct FrameSmoother {
    norms: std::collections::HashMap<(u64, usize), Vec<f64>>,
}

impl FrameSmoother {
    /// A detector's frames have a few lengths; anything more is dropped now and then.
    const MAX_SHAPES: usize = 64;

    pub fn smooth_into(&mut self, x: &[f64], k: &Kernel, out: &mut Vec<f64>) {
        let n = x.len();
        if self.norms.len() >= Self::MAX_SHAPES {
            self.norms.clear();
        }
        let norms = self
            .norms
            .entry((k.sigma.to_bits(), n))
            .or_insert_with(|| (0..n).map(|i| norm_at(k, n, i)).collect());
        let h = k.half;
        out.clear();
        out.extend(norms.iter().enumerate().map(|(i, norm)| {
            let lo = i.saturating_sub(h);
            let hi = (i + h + 1).min(n);
            dot(&x[lo..hi], &k.weights[lo + h - i..hi + h - i]) / norm
        }));
    }
}

/// Gaussian-smoothed copy of `x` with σ in samples (renormalised at the ends, as [`smooth_at`]).
pub fn gaussian(x: &[f64], sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 || x.is_empty() {
        return x.to_vec();
    }
    let k = Kernel::new(sigma);
    let mut out = Vec::new();
    smooth_into(x, &k, &mut out);
    out
}

/// [`gaussian`] into a reused buffer, with a built kernel.
pub fn smooth_into(x: &[f64], k: &Kernel, out: &mut Vec<f64>) {
    out.clear();
    out.extend((0..x.len()).map(|i| smooth_at(x, k, i)));
}

/// One value of [`gaussian`]: the smoothed `x` at index `i`.
pub fn gaussian_at(x: &[f64], sigma: f64, i: usize) -> f64 {
    if sigma <= 0.0 || x.is_empty() {
        return x.get(i).copied().unwrap_or(f64::NAN);
    }
    smooth_at(x, &Kernel::new(sigma), i)
}

/// Central-difference derivative per sample (one-sided at the ends).
pub fn derivative(x: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    derivative_into(x, &mut out);
    out
}

/// [`derivative`] into a reused buffer.
pub fn derivative_into(x: &[f64], out: &mut Vec<f64>) {
    let n = x.len();
    out.clear();
    out.extend(
        (0..n).map(|i| match (i.checked_sub(1), (i + 1 < n).then_some(i + 1)) {
            (Some(a), Some(b)) => (x[b] - x[a]) / 2.0,
            (None, Some(b)) => x[b] - x[i],
            (Some(a), None) => x[i] - x[a],
            (None, None) => 0.0,
        }),
    );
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
    dominant_period_with(x, lags).map(|p| (p.lag, p.r))
}

/// The period [`dominant_period_with`] finds: its lag, its autocorrelation and the
/// autocorrelation at the lags either side.
#[derive(Debug, Clone, Copy)]
pub struct Period {
    pub lag: usize,
    pub r: f64,
    pub before: f64,
    pub after: f64,
}

/// [`dominant_period`] with the autocorrelation at the lags either side of the one found.
pub fn dominant_period_with(x: &[f64], lags: std::ops::RangeInclusive<usize>) -> Option<Period> {
    let m = mean(x);
    let d: Vec<f64> = x.iter().map(|v| v - m).collect();
    let energy: f64 = dot(&d, &d);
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
            dot(&d[..d.len() - lag], &d[lag..]) / energy * d.len() as f64 / (d.len() - lag) as f64
        })
        .collect();
    let best = r[1..r.len() - 1].iter().copied().fold(f64::MIN, f64::max);
    (1..r.len() - 1)
        .find(|&i| r[i] >= r[i - 1] && r[i] >= r[i + 1] && r[i] >= 0.8 * best)
        .map(|i| Period {
            lag: lo - 1 + i,
            r: r[i],
            before: r[i - 1],
            after: r[i + 1],
        })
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

    /// The frame smoother's values are smooth_at's to the bit, whatever the frame's length
    /// against the kernel's, and whatever lengths came before.
    #[test]
    fn frame_smoothing_is_smooth_at_to_the_bit() {
        let x: Vec<f64> = (0..200)
            .map(|i| (i as f64 * 0.37).sin() * 3.1 + (i as f64 * 0.011).cos())
            .collect();
        let mut smoother = FrameSmoother::default();
        let mut out = Vec::new();
        for sigma in [0.5, 1.25, 7.5, 30.0] {
            let k = Kernel::new(sigma);
            for (from, n) in [
                (0, 75),
                (3, 74),
                (10, 75),
                (0, 1),
                (5, 2),
                (0, 200),
                (40, 76),
            ] {
                let frame = &x[from..from + n];
                smoother.smooth_into(frame, &k, &mut out);
                let expected: Vec<u64> =
                    (0..n).map(|i| smooth_at(frame, &k, i).to_bits()).collect();
                let got: Vec<u64> = out.iter().map(|v| v.to_bits()).collect();
                assert_eq!(got, expected, "σ {sigma}, {n} samples from {from}");
            }
        }
        smoother.smooth_into(&[], &Kernel::new(2.0), &mut out);
        assert!(out.is_empty());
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
