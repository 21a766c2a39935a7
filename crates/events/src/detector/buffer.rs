//! The detector's window of samples: time, vertical acceleration and yaw rate in three
//! contiguous arrays (the analysis reads slices of them, never a copy), trimmed at the front.

#[derive(Debug, Default)]
pub(super) struct Window {
    t: Vec<f64>,
    av: Vec<f64>,
    yaw: Vec<f64>,
    /// Index of the first sample still in the window (those before it are dropped lazily).
    start: usize,
    /// Absolute index (since the detector started) of element 0 of the arrays.
    base: usize,
}

impl Window {
    pub fn len(&self) -> usize {
        self.t.len() - self.start
    }

    pub fn push(&mut self, t: f64, av: f64, yaw: f64) {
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
        self.start = 0;
    }

    /// The time of the first / last sample.
    pub fn first_t(&self) -> Option<f64> {
        self.t.get(self.start).copied()
    }

    pub fn last(&self) -> Option<(f64, f64, f64)> {
        let i = self.t.len().checked_sub(1).filter(|&i| i >= self.start)?;
        Some((self.t[i], self.av[i], self.yaw[i]))
    }

    /// Drops the samples before `t_s`; memory is given back in amortised O(1).
    pub fn drop_before(&mut self, t_s: f64) {
        self.start += self.t[self.start..].partition_point(|&x| x < t_s);
        if self.start > 4096 && self.start * 2 > self.t.len() {
            for v in [&mut self.t, &mut self.av, &mut self.yaw] {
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

    /// The median interval of the first samples.
    pub fn median_interval(&self) -> f64 {
        let t = self.t();
        let mut dts: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        dts.sort_by(f64::total_cmp);
        dts[dts.len() / 2]
    }
}
