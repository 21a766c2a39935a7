//! Allan deviation and the noise terms read from it (IEEE Std 952-1997, IEEE Std 1554-2005).
//!
//! Rate ("frequency") samples y_i at interval τ0 are integrated to phase x_k = τ0·Σ_{i<k} y_i;
//! the overlapping Allan variance at τ = m·τ0 is
//! σ²(τ) = Σ_{i=0}^{N-2m-1} (x_{i+2m} − 2x_{i+m} + x_i)² / (2 τ² (N − 2m)),
//! N phase points; the non-overlapping one takes every m-th term only. These are the
//! estimators of Stable32 and allantools (`oadev`, `adev`).

/// Which averaging factors m to evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TauSet {
    /// m = 1, 2, 4, 8, …
    Octave,
    /// about 10 values per decade (log-spaced), plus every octave
    #[default]
    Decade,
    /// every m (cost grows with N²: only for short series)
    All,
}

impl TauSet {
    /// The names the command line takes.
    pub const NAMES: [&'static str; 3] = ["octave", "decade", "all"];
}

impl std::str::FromStr for TauSet {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "octave" => Ok(TauSet::Octave),
            "decade" => Ok(TauSet::Decade),
            "all" => Ok(TauSet::All),
            _ => Err(format!(
                "unknown set of averaging times `{s}` (octave, decade or all)"
            )),
        }
    }
}

/// Averaging factors for `n_phase` phase points (m ≤ (N − 1)/2, at least one full term).
pub fn averaging_factors(n_phase: usize, set: TauSet) -> Vec<usize> {
    let max_m = n_phase.saturating_sub(1) / 2;
    let mut ms = Vec::new();
    match set {
        TauSet::Octave => {
            let mut m = 1;
            while m <= max_m {
                ms.push(m);
                m *= 2;
            }
        }
        TauSet::Decade => {
            let mut k = 0;
            loop {
                let m = 10f64.powf(k as f64 / 10.0).round() as usize;
                if m > max_m {
                    break;
                }
                ms.push(m);
                k += 1;
            }
            // Every octave too, so the curve can be compared with octave tables point for point.
            ms.extend(averaging_factors(n_phase, TauSet::Octave));
            ms.sort_unstable();
            ms.dedup();
        }
        TauSet::All => ms.extend(1..=max_m),
    }
    ms
}

/// Phase from rate samples (mean removed first, which the second difference ignores anyway
/// but which keeps the running sum small and precise).
pub fn phase_from_rate(rate: &[f64], tau0: f64) -> Vec<f64> {
    let mean = rate.iter().sum::<f64>() / rate.len().max(1) as f64;
    let mut x = Vec::with_capacity(rate.len() + 1);
    let mut acc = 0.0;
    x.push(0.0);
    for &y in rate {
        acc += (y - mean) * tau0;
        x.push(acc);
    }
    x
}

/// One point of an Allan deviation curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllanPoint {
    pub m: usize,
    pub tau_s: f64,
    pub deviation: f64,
    /// Number of second differences averaged.
    pub terms: usize,
}

/// Allan deviation from phase data; `overlapping` = OADEV, else ADEV.
pub fn deviation_from_phase(
    phase: &[f64],
    tau0: f64,
    ms: &[usize],
    overlapping: bool,
) -> Vec<AllanPoint> {
    let n = phase.len();
    ms.iter()
        .filter(|&&m| m >= 1 && n > 2 * m)
        .map(|&m| {
            let stride = if overlapping { 1 } else { m };
            let mut sum = 0.0;
            let mut terms = 0usize;
            let mut i = 0;
            while i + 2 * m < n {
                let d = phase[i + 2 * m] - 2.0 * phase[i + m] + phase[i];
                sum += d * d;
                terms += 1;
                i += stride;
            }
            let tau = m as f64 * tau0;
            AllanPoint {
                m,
                tau_s: tau,
                deviation: (sum / (2.0 * terms as f64)).sqrt() / tau,
                terms,
            }
        })
        .collect()
}

/// Overlapping Allan deviation of rate samples at `fs` Hz.
pub fn oadev(rate: &[f64], fs: f64, set: TauSet) -> Vec<AllanPoint> {
    let tau0 = 1.0 / fs;
    let phase = phase_from_rate(rate, tau0);
    let ms = averaging_factors(phase.len(), set);
    deviation_from_phase(&phase, tau0, &ms, true)
}

pub use gait_model::formats::noise::NoiseTerms;

/// The three terms by a weighted least-squares fit of the Allan *variance* model
/// σ²(τ) = N²/τ + (0.664·B)² + K²·τ/3 (IEEE Std 952 annex C: independent noises add in
/// variance), so each term is read where it dominates and corrected for the others, instead of
/// from a single point where the slopes blend. Points beyond a tenth of the record (fewer than
/// ten independent clusters) are left out; weights follow the estimate's confidence
/// (clusters / σ⁴). A term the data do not support (fitted ≤ 0, or under a quarter of the
/// fitted variance at every τ) is `None`, never a guess.
pub fn noise_terms(curve: &[AllanPoint]) -> NoiseTerms {
    let record_s = curve
        .iter()
        .map(|p| (p.terms + 2 * p.m) as f64 * p.tau_s / p.m as f64)
        .fold(0.0, f64::max);
    let points: Vec<&AllanPoint> = curve
        .iter()
        .filter(|p| p.deviation > 0.0 && p.deviation.is_finite() && p.tau_s * 10.0 <= record_s)
        .collect();
    let min = points
        .iter()
        .min_by(|a, b| a.deviation.total_cmp(&b.deviation));
    let basis = |tau: f64| [1.0 / tau, 1.0, tau / 3.0];
    // Non-negative least squares over the 7 subsets of the 3 terms: the best fit whose
    // coefficients are all positive.
    let mut best: Option<(f64, [f64; 3])> = None;
    for mask in 1u8..8 {
        let active: Vec<usize> = (0..3).filter(|k| mask & (1 << k) != 0).collect();
        let Some(coef) = weighted_fit(&points, &active, record_s, basis) else {
            continue;
        };
        if active.iter().any(|&k| coef[k] <= 0.0) {
            continue;
        }
        let cost: f64 = points
            .iter()
            .map(|p| {
                let model: f64 = basis(p.tau_s).iter().zip(&coef).map(|(b, c)| b * c).sum();
                let v = p.deviation * p.deviation;
                weight(p, record_s) * (v - model).powi(2)
            })
            .sum();
        if best.is_none_or(|(c, _)| cost < c) {
            best = Some((cost, coef));
        }
    }
    let mut coef = best.map(|b| b.1).unwrap_or([0.0; 3]);
    // A term is only reported where the data show it: it must make up at least a quarter of
    // the fitted variance somewhere in the range read (else it is fitted noise).
    for k in 0..3 {
        let shows = points.iter().any(|p| {
            let b = basis(p.tau_s);
            let total: f64 = b.iter().zip(&coef).map(|(b, c)| b * c).sum();
            total > 0.0 && b[k] * coef[k] >= 0.25 * total
        });
        if !shows {
            coef[k] = 0.0;
        }
    }
    let positive = |v: f64| (v > 0.0).then_some(v);
    NoiseTerms {
        random_walk: positive(coef[0]).map(f64::sqrt),
        bias_instability: positive(coef[1]).map(|b| b.sqrt() / 0.664),
        rate_random_walk: positive(coef[2]).map(f64::sqrt),
        minimum_deviation: min.map(|p| p.deviation),
        minimum_tau_s: min.map(|p| p.tau_s),
    }
}

/// Confidence weight of an AVAR estimate: ~clusters / σ⁴.
fn weight(p: &AllanPoint, record_s: f64) -> f64 {
    (record_s / p.tau_s) / p.deviation.powi(4)
}

fn weighted_fit(
    points: &[&AllanPoint],
    active: &[usize],
    record_s: f64,
    basis: impl Fn(f64) -> [f64; 3],
) -> Option<[f64; 3]> {
    let k = active.len();
    if points.len() < k {
        return None;
    }
    // Normal equations (k ≤ 3), solved by Gaussian elimination with partial pivoting.
    let mut a = [[0.0f64; 4]; 3];
    for p in points {
        let w = weight(p, record_s);
        let b = basis(p.tau_s);
        let v = p.deviation * p.deviation;
        for (r, &kr) in active.iter().enumerate() {
            for (c, &kc) in active.iter().enumerate() {
                a[r][c] += w * b[kr] * b[kc];
            }
            a[r][k] += w * b[kr] * v;
        }
    }
    for col in 0..k {
        let pivot = (col..k).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        a.swap(col, pivot);
        if a[col][col].abs() < 1e-300 {
            return None;
        }
        for row in 0..k {
            if row != col {
                let f = a[row][col] / a[col][col];
                let pivot_row = a[col];
                for (v, p) in a[row][col..=k].iter_mut().zip(&pivot_row[col..=k]) {
                    *v -= f * p;
                }
            }
        }
    }
    let mut coef = [0.0; 3];
    for (r, &kr) in active.iter().enumerate() {
        coef[kr] = a[r][k] / a[r][r];
    }
    Some(coef)
}

#[cfg(test)]
mod tests;
