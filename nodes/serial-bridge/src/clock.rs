//! Device clock → host clock. The device's sample counter is its clock (sample n was measured
//! at n / ODR of device time); Bluetooth delivers frames late and in bursts, so a receive time
//! is only an upper bound of the true time. The fit follows the *lower envelope* of
//! (counter, receive time): per block of samples the least-delayed one, and the line below the
//! recent block minima that is nearest to them (which also learns the device's rate error, ppm).

use std::collections::VecDeque;

/// Blocks of the lower envelope per second of samples.
pub const BLOCKS_PER_SECOND: u64 = 2;

/// Sans-IO fit of host time (Unix ns) as a linear function of the unwrapped sample counter.
#[derive(Debug, Clone)]
pub struct ClockFit {
    nominal_period_ns: f64,
    block_samples: u64,
    max_blocks: usize,
    origin: Option<(u64, u64)>,
    /// (x = samples since origin, y = receive time - origin - x * nominal period), minimum per block.
    blocks: VecDeque<(f64, f64)>,
    current: Option<(u64, f64, f64)>,
    line: (f64, f64),
}

impl ClockFit {
    /// `odr_hz`: nominal sample rate; the envelope uses blocks of ~1/2 s and the last ~60 s
    /// (several blocks a second, so that a second read late by a busy host is outvoted).
    pub fn new(odr_hz: f64) -> ClockFit {
        let odr = if odr_hz.is_finite() && odr_hz > 0.0 {
            odr_hz
        } else {
            crate::core::THESIS_ODR_HZ
        };
        ClockFit {
            nominal_period_ns: 1e9 / odr,
            block_samples: (odr / BLOCKS_PER_SECOND as f64).round().max(1.0) as u64,
            max_blocks: 60 * BLOCKS_PER_SECOND as usize,
            origin: None,
            blocks: VecDeque::new(),
            current: None,
            line: (0.0, 0.0),
        }
    }

    pub fn reset(&mut self) {
        self.origin = None;
        self.blocks.clear();
        self.current = None;
        self.line = (0.0, 0.0);
    }

    pub fn is_started(&self) -> bool {
        self.origin.is_some()
    }

    /// Completed blocks (of about 1 / `BLOCKS_PER_SECOND` s) in the envelope.
    pub fn blocks(&self) -> usize {
        self.blocks.len()
    }

    /// Adds the receive time of sample `n`.
    pub fn push(&mut self, n: u64, host_ns: u64) {
        let (n0, h0) = *self.origin.get_or_insert((n, host_ns));
        let x = n.saturating_sub(n0) as f64;
        let y = host_ns as f64 - h0 as f64 - x * self.nominal_period_ns;
        let block = n.saturating_sub(n0) / self.block_samples;
        match self.current {
            Some((b, _, min_y)) if b == block => {
                if y < min_y {
                    self.current = Some((b, x, y));
                }
            }
            Some((_, cx, cy)) => {
                self.blocks.push_back((cx, cy));
                while self.blocks.len() > self.max_blocks {
                    self.blocks.pop_front();
                }
                self.current = Some((block, x, y));
                self.refit();
            }
            None => self.current = Some((block, x, y)),
        }
        if self.blocks.len() < 2 {
            // Until two blocks are complete: nominal rate, offset = the least-delayed sample so far.
            let (_, cx, cy) = self.current.unwrap_or((0, x, y));
            let best = self
                .blocks
                .iter()
                .chain(std::iter::once(&(cx, cy)))
                .fold(f64::INFINITY, |m, p| m.min(p.1));
            self.line = (best, 0.0);
        }
    }

    fn refit(&mut self) {
        // Completed blocks only: the current block's minimum is not known yet.
        self.line = lower_envelope(self.blocks.make_contiguous());
    }

    /// Fitted host time of sample `n`, Unix ns.
    pub fn time_of(&self, n: u64) -> Option<u64> {
        let (n0, h0) = self.origin?;
        let x = n as f64 - n0 as f64;
        let t = h0 as f64 + x * self.nominal_period_ns + self.line.0 + self.line.1 * x;
        (t > 0.0).then_some(t.round() as u64)
    }

    /// Device rate error relative to the nominal rate, in parts per million (+ = device slow).
    pub fn drift_ppm(&self) -> f64 {
        self.line.1 / self.nominal_period_ns * 1e6
    }
}

/// The line below every point that is closest to them on average (the linear programme of Moon,
/// Skelly & Towsley, "Estimation and removal of clock skew from network delay measurements",
/// 1999): delays are only ever added (Bluetooth bursts, a stalled link, a busy host that reads
/// late), so a block minimum above the line is a late one and must not pull it, as it would a
/// least-squares fit. The optimum is the edge of the points' lower convex hull above their mean
/// x. `points` are in increasing x.
fn lower_envelope(points: &[(f64, f64)]) -> (f64, f64) {
    match points {
        [] => return (0.0, 0.0),
        [p] => return (p.1, 0.0),
        _ => {}
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    for &p in points {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let mean_x = points.iter().map(|p| p.0).sum::<f64>() / points.len() as f64;
    let line = |e: &[(f64, f64)]| {
        let slope = (e[1].1 - e[0].1) / (e[1].0 - e[0].0);
        (e[0].1 - slope * e[0].0, slope)
    };
    // The edges that span the mean x; where a vertex is on it (few blocks) both edges are
    // optimal, and the one nearer the nominal rate is taken (a late first block must not tilt it).
    hull.windows(2)
        .filter(|e| e[0].0 <= mean_x && e[1].0 >= mean_x && e[1].0 > e[0].0)
        .map(line)
        .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .unwrap_or((hull[0].1, 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic pseudo-random delays (ns) standing in for Bluetooth bursts.
    fn delays(n: usize) -> Vec<u64> {
        let mut s = 12345u64;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                // Burst model: samples wait for the next 20-40 ms delivery.
                200_000 + (s >> 33) % 40_000_000
            })
            .collect()
    }

    #[test]
    fn follows_the_lower_envelope_and_learns_the_rate_error() {
        let fs = 238.0 * (1.0 + 80e-6); // device 80 ppm fast
        let t0 = 1_700_000_000_000_000_000u64;
        let d = delays(238 * 120);
        let mut fit = ClockFit::new(238.0);
        let mut worst_after_warmup = 0f64;
        for (n, delay) in d.iter().enumerate() {
            let truth = t0 + (n as f64 * 1e9 / fs) as u64;
            fit.push(n as u64, truth + delay);
            if n > 238 * 3 {
                let err = fit.time_of(n as u64).unwrap() as f64 - truth as f64;
                worst_after_warmup = worst_after_warmup.max(err.abs());
            }
        }
        assert!(worst_after_warmup < 1e6, "error {worst_after_warmup} ns");
        assert!(
            (fit.drift_ppm() + 80.0).abs() < 10.0,
            "drift {}",
            fit.drift_ppm()
        );
    }

    #[test]
    fn a_stalled_block_does_not_pull_the_fit() {
        let t0 = 1_700_000_000_000_000_000u64;
        let d = delays(238 * 30);
        let mut fit = ClockFit::new(238.0);
        for (n, delay) in d.iter().enumerate() {
            let truth = t0 + (n as f64 * 1e9 / 238.0) as u64;
            let stall = if (238 * 10..238 * 12).contains(&n) {
                500_000_000
            } else {
                0
            };
            fit.push(n as u64, truth + delay + stall);
        }
        let n = 238 * 30 - 1;
        let truth = t0 + (n as f64 * 1e9 / 238.0) as u64;
        let err = fit.time_of(n as u64).unwrap() as f64 - truth as f64;
        assert!(err.abs() < 1e6, "{err}");
    }

    /// A busy host reads late: for seconds at a time even the least-delayed sample is 0.5-3 ms
    /// late (here two seconds in three after the first ten), which pulled a least-squares line
    /// up by more than a millisecond (1.52 ms on this stream with the 1-s blocks of before; the
    /// 10-minute link test beside the whole test suite: 1.39 ms). In the first seconds no fit
    /// can tell such a spell from a rate error.
    #[test]
    fn a_busy_host_reading_late_does_not_lift_the_fit() {
        let fs = 238.0 * (1.0 - 60e-6);
        let t0 = 1_700_000_000_000_000_000u64;
        let d = delays(238 * 120);
        let mut fit = ClockFit::new(238.0);
        let mut worst = 0f64;
        let mut s = 99u64;
        for (n, delay) in d.iter().enumerate() {
            let second = n / 238;
            let late = if second >= 10 && second % 3 != 1 {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                500_000 + (s >> 33) % 2_500_000
            } else {
                0
            };
            let truth = t0 + (n as f64 * 1e9 / fs) as u64;
            fit.push(n as u64, truth + delay + late);
            if fit.blocks() >= crate::core::WARMUP_BLOCKS {
                let err = fit.time_of(n as u64).unwrap() as f64 - truth as f64;
                worst = worst.max(err.abs());
            }
        }
        assert!(worst < 0.6e6, "error {worst} ns");
        assert!(
            (fit.drift_ppm() - 60.0).abs() < 5.0,
            "drift {}",
            fit.drift_ppm()
        );
    }

    #[test]
    fn a_late_first_block_does_not_tilt_the_first_fit() {
        let t0 = 1_700_000_000_000_000_000u64;
        let mut fit = ClockFit::new(238.0);
        let mut n = 0;
        while fit.blocks() < crate::core::WARMUP_BLOCKS {
            let late = if n < 238 { 3_000_000 } else { 200_000 };
            fit.push(n, t0 + (n as f64 * 1e9 / 238.0) as u64 + late);
            n += 1;
        }
        let n = 238 * 4;
        let err = fit.time_of(n).unwrap() as f64 - (t0 + (n as f64 * 1e9 / 238.0) as u64) as f64;
        assert!((err - 200_000.0).abs() < 0.1e6, "error {err} ns");
    }
}
