//! Device clock → host clock. The device's sample counter is its clock (sample n was measured
//! at n / ODR of device time); Bluetooth delivers frames late and in bursts, so a receive time
//! is only an upper bound of the true time. The fit follows the *lower envelope* of
//! (counter, receive time): per block of samples the least-delayed one, and a least-squares
//! line through the recent block minima (which also learns the device's rate error, ppm).

use std::collections::VecDeque;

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
    /// `odr_hz`: nominal sample rate; the envelope uses blocks of ~1 s and the last ~60 s.
    pub fn new(odr_hz: f64) -> ClockFit {
        let odr = if odr_hz.is_finite() && odr_hz > 0.0 {
            odr_hz
        } else {
            crate::core::THESIS_ODR_HZ
        };
        ClockFit {
            nominal_period_ns: 1e9 / odr,
            block_samples: odr.round().max(1.0) as u64,
            max_blocks: 60,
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

    /// Completed blocks (of about one second) in the envelope.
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
        let points: Vec<(f64, f64)> = self.blocks.iter().copied().collect();
        let mut line = least_squares(&points);
        // Blocks delayed as a whole (a Bluetooth stall) sit above the envelope: drop and refit.
        let kept: Vec<(f64, f64)> = points
            .iter()
            .copied()
            .filter(|&(x, y)| y - (line.0 + line.1 * x) < 2e6)
            .collect();
        if kept.len() >= 2 && kept.len() < points.len() {
            line = least_squares(&kept);
        }
        self.line = line;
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

fn least_squares(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    if points.len() < 2 {
        return (points.first().map_or(0.0, |p| p.1), 0.0);
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - slope * mx, slope)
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
}
