//! The detector's window of samples: time, vertical acceleration, yaw rate and the horizontal
//! velocity of the trunk's sway in contiguous arrays (the analysis reads slices of them, never
//! a copy), trimmed at the front.

#[derive(Debug, Default)]
pub(super) struct Window {
    t: Vec<f64>,
    av: Vec<f64>,
    yaw: Vec<f64>,
    /// The horizontal acceleration in the sensor's axes integrated (with a leak) from the
    /// window's first sample: the sway's velocity.
    sway: [Vec<f64>; 3],
    /// The pendulum's exchange of speed for height: the horizontal acceleration (sensor's
    /// axes) times the vertical velocity, both high-passed alike, summed from the window's
    /// first sample (prefix sums: a step's sum is a difference).
    pendulum: [Vec<f64>; 3],
    /// The vertical velocity (leaky, as the sway), the high-pass filters' means (horizontal
    /// acceleration, vertical velocity) and the last vertical acceleration.
    vertical_velocity: f64,
    means: [f64; 4],
    last_av: f64,
    last_up: [f64; 3],
    /// Index of the first sample still in the window (those before it are dropped lazily).
    start: usize,
    /// Absolute index (since the detector started) of element 0 of the arrays.
    base: usize,
    last_horizontal: [f64; 3],
    /// The last interval, its leak factor and its high-pass factor.
    leak: (f64, f64, f64),
}

/// Time constant of the high-pass before the pendulum's product, s: the step's rhythm kept,
/// the slow drift of the leaky vertical velocity and of a turn's acceleration gone.
const PENDULUM_HIGH_PASS_S: f64 = 0.25;

impl Window {
    pub fn len(&self) -> usize {
        self.t.len() - self.start
    }

    /// One sample; the sway velocity leaks with time constant `leak_s`.
    pub fn push(
        &mut self,
        t: f64,
        av: f64,
        yaw: f64,
        horizontal: [f64; 3],
        up: [f64; 3],
        leak_s: f64,
    ) {
        // Trapezoids over the interval from the previous sample (none before the first); the
        // leak's factor is computed again only when the interval changes.
        let last = self.t.len().checked_sub(1);
        let dt = last.map_or(0.0, |i| t - self.t[i]);
        if dt != self.leak.0 {
            self.leak = (dt, (-dt / leak_s).exp(), (-dt / PENDULUM_HIGH_PASS_S).exp());
        }
        for (k, v) in self.sway.iter_mut().enumerate() {
            let next = match last {
                Some(i) => {
                    v[i] * self.leak.1 + 0.5 * (self.last_horizontal[k] + horizontal[k]) * dt
                }
                None => 0.0,
            };
            v.push(next);
        }
        // The same first-order high-pass on both factors: their product's mean keeps the phase
        // between them (a filter's own phase shift cancels).
        let (leak, keep) = (self.leak.1, self.leak.2);
        let product = match last {
            Some(i) => {
                self.vertical_velocity =
                    self.vertical_velocity * leak + 0.5 * (self.last_av + av) * dt;
                let x = [
                    horizontal[0],
                    horizontal[1],
                    horizontal[2],
                    self.vertical_velocity,
                ];
                for (m, x) in self.means.iter_mut().zip(x) {
                    *m = keep * *m + (1.0 - keep) * x;
                }
                let vz = x[3] - self.means[3];
                let sum = |k: usize| self.pendulum[k][i] + (x[k] - self.means[k]) * vz * dt;
                [sum(0), sum(1), sum(2)]
            }
            None => {
                self.vertical_velocity = 0.0;
                self.means = [horizontal[0], horizontal[1], horizontal[2], 0.0];
                [0.0; 3]
            }
        };
        for (v, p) in self.pendulum.iter_mut().zip(product) {
            v.push(p);
        }
        self.last_av = av;
        self.last_up = up;
        self.last_horizontal = horizontal;
        self.t.push(t);
        self.av.push(av);
        self.yaw.push(yaw);
    }

    /// Absolute index of the window's first sample.
    pub fn first_abs(&self) -> usize {
        self.base + self.start
    }

    pub fn clear(&mut self) {
        self.base += self.t.len();
        self.t.clear();
        self.av.clear();
        self.yaw.clear();
        for v in self.sway.iter_mut().chain(&mut self.pendulum) {
            v.clear();
        }
        self.start = 0;
    }

    /// The time of the first / last sample.
    pub fn first_t(&self) -> Option<f64> {
        self.t.get(self.start).copied()
    }

    pub fn last(&self) -> Option<(f64, f64, f64, [f64; 3])> {
        let i = self.t.len().checked_sub(1).filter(|&i| i >= self.start)?;
        Some((self.t[i], self.av[i], self.yaw[i], self.last_horizontal))
    }

    /// The earth's vertical in the sensor's axes at the last sample.
    pub fn last_up(&self) -> [f64; 3] {
        self.last_up
    }

    /// The pendulum's product summed over the window's samples `from..to` (indices into the
    /// window's slices), per axis of the sensor.
    pub fn pendulum_between(&self, from: usize, to: usize) -> [f64; 3] {
        let (a, b) = (self.start + from, self.start + to);
        [0, 1, 2].map(|k| self.pendulum[k][b] - self.pendulum[k][a])
    }

    /// Drops the samples before `t_s`; memory is given back in amortised O(1).
    pub fn drop_before(&mut self, t_s: f64) {
        self.start += self.t[self.start..].partition_point(|&x| x < t_s);
        if self.start > 4096 && self.start * 2 > self.t.len() {
            let [sx, sy, sz] = &mut self.sway;
            let [px, py, pz] = &mut self.pendulum;
            for v in [
                &mut self.t,
                &mut self.av,
                &mut self.yaw,
                sx,
                sy,
                sz,
                px,
                py,
                pz,
            ] {
                v.drain(..self.start);
            }
            self.base += self.start;
            self.start = 0;
        }
    }

    pub fn t(&self) -> &[f64] {
        &self.t[self.start..]
    }

    pub fn av(&self) -> &[f64] {
        &self.av[self.start..]
    }

    pub fn yaw(&self) -> &[f64] {
        &self.yaw[self.start..]
    }

    /// Component `k` of the integrated horizontal acceleration.
    pub fn sway(&self, k: usize) -> &[f64] {
        &self.sway[k][self.start..]
    }

    /// The median interval of the first samples.
    pub fn median_interval(&self) -> f64 {
        let t = self.t();
        let mut dts: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        dts.sort_by(f64::total_cmp);
        dts[dts.len() / 2]
    }
}
