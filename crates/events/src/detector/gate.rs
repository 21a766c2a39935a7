//! The walking gate and the turn rate at a coarse rate: block means of the stream at about
//! 25 Hz (walking lies below 3 Hz), so that the 3-s frames of the gate and the 0.3-s smoothing
//! of the yaw rate cost little at any sampling rate (the yaw rate's smoothing once per block).

use super::smoothed::Smoothed;
use crate::signal::{self, Kernels};

/// The gate's rate, Hz: block means of `round(fs / GATE_HZ)` samples (at least one).
pub const GATE_HZ: f64 = 25.0;

#[derive(Debug, Default)]
pub(super) struct Gate {
    /// Samples per block.
    m: usize,
    /// Where the blocks start: at `phase` + whole blocks (s), and the sampling rate.
    grid: (f64, f64),
    /// The block being filled: sums of time, vertical acceleration and yaw rate, and count,
    /// and its number on the grid.
    partial: (f64, f64, f64, usize),
    block: Option<i64>,
    /// Block means; `base` is the absolute block index of element 0.
    t: Vec<f64>,
    av: Vec<f64>,
    yaw: Vec<f64>,
    base: usize,
    turn: Smoothed,
    scratch: (Vec<f64>, Vec<f64>),
    frames: signal::FrameSmoother,
}

impl Gate {
    /// Samples per block at a sampling rate `fs`.
    pub fn block_size(fs: f64) -> usize {
        ((fs / GATE_HZ).round() as usize).max(1)
    }

    /// The sampling rate, and where the blocks start: at `phase_s` and whole blocks from it
    /// (the stream's time of sample 0 for blocks counted from it).
    pub fn set_rate(&mut self, fs: f64, phase_s: f64) {
        self.m = Self::block_size(fs);
        self.grid = (phase_s, fs);
    }

    /// The gate's own rate, Hz.
    pub fn rate(&self, fs: f64) -> f64 {
        fs / self.m as f64
    }

    pub fn clear(&mut self) {
        self.base += self.t.len();
        self.t.clear();
        self.av.clear();
        self.yaw.clear();
        self.partial = (0.0, 0.0, 0.0, 0);
        self.block = None;
        self.turn.clear();
    }

    pub fn push(&mut self, t: f64, av: f64, yaw: f64) {
        if self.m == 0 {
            return;
        }
        // The sample's number on the grid (rounded: stamps jitter), and its block's.
        let (phase, fs) = self.grid;
        let n = ((t - phase) * fs).round() as i64;
        let m = self.m as i64;
        let block = n.div_euclid(m);
        if self.block.is_some_and(|b| b != block) {
            self.flush();
        }
        self.block = Some(block);
        let p = &mut self.partial;
        *p = (p.0 + t, p.1 + av, p.2 + yaw, p.3 + 1);
        if n.rem_euclid(m) == m - 1 || p.3 >= self.m {
            self.flush();
        }
    }

    fn flush(&mut self) {
        let p = self.partial;
        if p.3 > 0 {
            let n = p.3 as f64;
            self.t.push(p.0 / n);
            self.av.push(p.1 / n);
            self.yaw.push(p.2 / n);
        }
        self.partial = (0.0, 0.0, 0.0, 0);
        self.block = None;
    }

    /// Drops the blocks before `t_s`.
    pub fn drop_before(&mut self, t_s: f64) {
        let n = self.t.partition_point(|&x| x < t_s);
        if n > 1024 || (n > 0 && n == self.t.len()) {
            for v in [&mut self.t, &mut self.av, &mut self.yaw] {
                v.drain(..n);
            }
            self.base += n;
        }
        self.turn.drop_before(self.base);
    }

    /// The walking band (the difference of two Gaussian smoothings, `low_s` and `trend_s`) of
    /// the blocks centred in `from..to` seconds.
    pub fn band(
        &mut self,
        kernels: &mut Kernels,
        fs: f64,
        low_s: f64,
        trend_s: f64,
        from: f64,
        to: f64,
    ) -> &[f64] {
        let rate = self.rate(fs);
        let (a, b) = (
            self.base + self.t.partition_point(|&x| x < from),
            self.base + self.t.partition_point(|&x| x < to),
        );
        let (lo_sigma, trend_sigma) = (low_s * rate, trend_s * rate);
        // Over the frame alone (renormalised at its ends), as the band was first defined.
        let frame = &self.av[a - self.base..b - self.base];
        let (lo, trend) = (&mut self.scratch.0, &mut self.scratch.1);
        self.frames.smooth_into(frame, &kernels.get(lo_sigma), lo);
        self.frames
            .smooth_into(frame, &kernels.get(trend_sigma), trend);
        for (l, t) in lo.iter_mut().zip(trend.iter()) {
            *l -= t;
        }
        lo
    }

    /// The yaw rate smoothed over `sigma_s` at the blocks around `from..to` seconds, as
    /// (block time, rate) for interpolation.
    pub fn smoothed_yaw(
        &mut self,
        kernels: &mut Kernels,
        fs: f64,
        sigma_s: f64,
        from: f64,
        to: f64,
    ) -> (&[f64], &[f64]) {
        let sigma = sigma_s * self.rate(fs);
        // One block either side, for interpolation.
        let a = self.t.partition_point(|&x| x < from).saturating_sub(1);
        let b = (self.t.partition_point(|&x| x < to) + 1).min(self.t.len());
        let k = kernels.get(sigma);
        let out = &mut self.scratch.0;
        self.turn
            .values(&self.yaw, self.base, &k, self.base + a, self.base + b, out);
        (&self.t[a..a + out.len()], out)
    }
}

/// Linear interpolation of `(t, v)` (time-ordered) at `x`, held at the ends.
pub(super) fn interpolate(t: &[f64], v: &[f64], x: f64) -> f64 {
    let i = t.partition_point(|&ti| ti < x);
    match (i, t.len()) {
        (_, 0) => f64::NAN,
        (0, _) => v[0],
        (i, n) if i >= n => v[n - 1],
        (i, _) => {
            let w = (x - t[i - 1]) / (t[i] - t[i - 1]);
            v[i - 1] + w * (v[i] - v[i - 1])
        }
    }
}

/// The step period (s) and its normalised autocorrelation in the walking band: the shortest
/// lag that is a local maximum within 80 % of the best (a step, not a stride), refined between
/// blocks by a parabola through the autocorrelation around it.
pub(super) fn step_period(band: &[f64], rate: f64, min_s: f64, max_s: f64) -> Option<(f64, f64)> {
    let lags = ((min_s * rate).floor() as usize).max(1)..=(max_s * rate).ceil() as usize;
    let p = signal::dominant_period_with(band, lags)?;
    let curvature = p.before - 2.0 * p.r + p.after;
    let shift = if curvature < 0.0 {
        (0.5 * (p.before - p.after) / curvature).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Some(((p.lag as f64 + shift) / rate, p.r))
}
