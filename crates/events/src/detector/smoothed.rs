//! Gaussian smoothing of a growing array with each value computed once: the detector analyses
//! overlapping stretches of the stream interval after interval, so values are cached by their
//! absolute index (and kernel). A value whose kernel is cut by the array's current end is
//! computed when asked but not kept: it changes as samples arrive.
use crate::signal::{Kernel, smooth_at};

#[derive(Debug, Default)]
pub(super) struct Smoothed {
    /// The kernel the cache holds values of (its σ's bits).
    sigma_bits: Option<u64>,
    /// Absolute index of `values[0]`.
    offset: usize,
    values: Vec<f64>,
}

impl Smoothed {
    pub fn clear(&mut self) {
        self.sigma_bits = None;
        self.values.clear();
    }

    /// Forgets values before absolute index `abs` (memory stays bounded).
    pub fn drop_before(&mut self, abs: usize) {
        if abs > self.offset {
            let n = (abs - self.offset).min(self.values.len());
            if n > 4096 || n == self.values.len() {
                self.values.drain(..n);
                self.offset += n;
            }
        }
    }

    /// The smoothed `src` (whose element 0 has absolute index `src_abs`) over the absolute
    /// indices `from..to`, into `out`; renormalised at the ends of `src`.
    pub fn values(
        &mut self,
        src: &[f64],
        src_abs: usize,
        kernel: &Kernel,
        from: usize,
        to: usize,
        out: &mut Vec<f64>,
    ) {
        out.clear();
        let end = src_abs + src.len();
        let (from, to) = (from.max(src_abs), to.min(end));
        if from >= to {
            return;
        }
        // A new kernel, or a stretch that does not join the cache: start again at `from`.
        let cached_end = self.offset + self.values.len();
        let sigma_bits = kernel.sigma.to_bits();
        if self.sigma_bits != Some(sigma_bits) || from < self.offset || from > cached_end {
            self.sigma_bits = Some(sigma_bits);
            self.offset = from;
            self.values.clear();
        }
        // Values whose kernel lies inside `src` are final.
        let complete_end = end.saturating_sub(kernel.half);
        let mut i = self.offset + self.values.len();
        while i < to.min(complete_end) {
            self.values.push(smooth_at(src, kernel, i - src_abs));
            i += 1;
        }
        let cached_to = (self.offset + self.values.len()).min(to);
        if from < cached_to {
            out.extend_from_slice(&self.values[from - self.offset..cached_to - self.offset]);
        }
        for j in cached_to.max(from)..to {
            out.push(smooth_at(src, kernel, j - src_abs));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cached values are the values computed afresh, whatever stretches are asked for and
    /// however the array grows.
    #[test]
    fn cached_values_equal_fresh_ones() {
        let kernel = Kernel::new(4.0);
        let signal: Vec<f64> = (0..400).map(|i| ((i * 37) % 11) as f64).collect();
        let mut cache = Smoothed::default();
        let mut out = Vec::new();
        for (len, from, to) in [
            (100, 10, 60),
            (150, 30, 120),
            (300, 100, 290),
            (400, 0, 400),
        ] {
            let src = &signal[..len];
            cache.values(src, 0, &kernel, from, to, &mut out);
            let fresh: Vec<f64> = (from..to.min(len))
                .map(|i| smooth_at(src, &kernel, i))
                .collect();
            assert_eq!(out, fresh, "{len} {from} {to}");
        }
        // With the array's front dropped (absolute indices kept).
        let src = &signal[200..];
        cache.drop_before(200);
        cache.values(src, 200, &kernel, 250, 380, &mut out);
        let fresh: Vec<f64> = (250..380)
            .map(|i| smooth_at(src, &kernel, i - 200))
            .collect();
        assert_eq!(out, fresh);
    }
}
