//! Detection of quasi-static periods (the unit at rest), after Saxena et al. (2005) as the
//! thesis implements it (appendix C): the variance of each axis over a sliding window,
//! relative to the variance of that axis at rest, averaged over the six axes. Two changes
//! make it usable in the field: the statistic is the plain variance ratio (the thesis squared
//! it and divided by hand-set RMS values), and the mean rotation rate must also be small, so
//! that a slow constant-rate turn (low variance) is not taken for rest.
//!
//! Streaming: [`StaticDetector::push`] answers for the sample half a window back (latency
//! `window / 2`); [`static_intervals`] runs the same core over a whole record.
use std::collections::VecDeque;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticParams {
    /// Sliding window, seconds.
    pub window_s: f64,
    /// Static when the mean variance ratio is below this.
    pub threshold: f64,
    /// ... and the mean rotation rate over the window is below this (rad/s). It must exceed the
    /// uncalibrated gyroscope bias (the thesis allows up to 3 °/s).
    pub max_rate_radps: f64,
    /// Intervals shorter than this are discarded (offline).
    pub min_duration_s: f64,
}

impl Default for StaticParams {
    fn default() -> Self {
        StaticParams {
            window_s: 0.5,
            threshold: 4.0,
            max_rate_radps: 0.1,
            min_duration_s: 1.0,
        }
    }
}

/// Variance of each axis (acc x,y,z, gyr x,y,z) at rest: from a rest recording or the noise
/// model (σ² = N²·fs for a random-walk coefficient N).
pub type RestVariance = [f64; 6];

pub struct StaticDetector {
    params: StaticParams,
    rest: RestVariance,
    window: usize,
    buffer: VecDeque<[f64; 6]>,
    sum: [f64; 6],
    sum_sq: [f64; 6],
    /// Samples pushed so far.
    index: u64,
}

impl StaticDetector {
    pub fn new(fs: f64, rest: RestVariance, params: StaticParams) -> Self {
        let window = ((params.window_s * fs).round() as usize).max(3) | 1;
        StaticDetector {
            params,
            rest: rest.map(|v| v.max(1e-12)),
            window,
            buffer: VecDeque::with_capacity(window + 1),
            sum: [0.0; 6],
            sum_sq: [0.0; 6],
            index: 0,
        }
    }

    /// Samples between a sample and its decision.
    pub fn latency(&self) -> usize {
        self.window / 2
    }

    /// Adds a sample (acc m/s², gyr rad/s); returns the decision for sample `index - latency`
    /// once the window is full: `(sample index, is static, statistic)`.
    pub fn push(&mut self, acc: [f64; 3], gyr: [f64; 3]) -> Option<(u64, bool, f64)> {
        let x = [acc[0], acc[1], acc[2], gyr[0], gyr[1], gyr[2]];
        self.buffer.push_back(x);
        for ((sum, sq), v) in self.sum.iter_mut().zip(&mut self.sum_sq).zip(x) {
            *sum += v;
            *sq += v * v;
        }
        if self.buffer.len() > self.window
            && let Some(old) = self.buffer.pop_front()
        {
            for ((sum, sq), v) in self.sum.iter_mut().zip(&mut self.sum_sq).zip(old) {
                *sum -= v;
                *sq -= v * v;
            }
        }
        self.index += 1;
        if self.buffer.len() < self.window {
            return None;
        }
        let n = self.window as f64;
        let ratio = (0..6)
            .map(|k| {
                let mean = self.sum[k] / n;
                let var = (self.sum_sq[k] / n - mean * mean).max(0.0) * n / (n - 1.0);
                var / self.rest[k]
            })
            .sum::<f64>()
            / 6.0;
        let rate = (0..3)
            .map(|k| (self.sum[3 + k] / n).powi(2))
            .sum::<f64>()
            .sqrt();
        let is_static = ratio < self.params.threshold && rate < self.params.max_rate_radps;
        Some((self.index - 1 - self.latency() as u64, is_static, ratio))
    }
}

/// Static intervals `[start, end)` (sample indices) of a whole record, at least
/// `min_duration_s` long. Samples within half a window of the ends are never static.
pub fn static_intervals(
    acc: &[[f64; 3]],
    gyr: &[[f64; 3]],
    fs: f64,
    rest: RestVariance,
    params: StaticParams,
) -> Vec<(usize, usize)> {
    let mut detector = StaticDetector::new(fs, rest, params);
    let min_len = (params.min_duration_s * fs).round() as usize;
    let mut intervals = Vec::new();
    let mut start: Option<usize> = None;
    let mut last = 0usize;
    for (a, g) in acc.iter().zip(gyr) {
        if let Some((i, is_static, _)) = detector.push(*a, *g) {
            let i = i as usize;
            last = i;
            match (is_static, start) {
                (true, None) => start = Some(i),
                (false, Some(s)) => {
                    if i - s >= min_len {
                        intervals.push((s, i));
                    }
                    start = None;
                }
                _ => {}
            }
        }
    }
    if let Some(s) = start
        && last + 1 - s >= min_len
    {
        intervals.push((s, last + 1));
    }
    intervals
}

/// Per-axis variance of a record known to be at rest.
pub fn rest_variance(acc: &[[f64; 3]], gyr: &[[f64; 3]]) -> RestVariance {
    let n = acc.len().min(gyr.len()).max(2) as f64;
    let mut out = [0.0; 6];
    for k in 0..6 {
        let get = |i: usize| if k < 3 { acc[i][k] } else { gyr[i][k - 3] };
        let mean = (0..n as usize).map(get).sum::<f64>() / n;
        out[k] = (0..n as usize)
            .map(|i| (get(i) - mean).powi(2))
            .sum::<f64>()
            / (n - 1.0);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Noise(u64);
    impl Noise {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            // Sum of 12 uniforms - 6: unit variance, near Gaussian.
            (0..12)
                .map(|_| {
                    self.0 ^= self.0 << 13;
                    self.0 ^= self.0 >> 7;
                    self.0 ^= self.0 << 17;
                    (self.0 >> 11) as f64 / (1u64 << 53) as f64
                })
                .sum::<f64>()
                - 6.0
        }
    }

    /// Rest 3 s, rotation about x at up to 2 rad/s for 2 s, rest 3 s, constant 0.5 rad/s turn
    /// for 2 s, rest 2 s; 100 Hz, MEMS-like noise, a 2 °/s gyroscope bias.
    fn session() -> (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<bool>) {
        let fs = 100.0;
        let mut n = Noise(99);
        let (mut acc, mut gyr, mut truth) = (vec![], vec![], vec![]);
        let bias = 2f64.to_radians();
        let mut angle = 0.0f64;
        for i in 0..1200 {
            let t = i as f64 / fs;
            let rate = if (3.0..5.0).contains(&t) {
                2.0 * (std::f64::consts::PI * (t - 3.0) / 2.0).sin()
            } else if (8.0..10.0).contains(&t) {
                0.5
            } else {
                0.0
            };
            angle += rate / fs;
            truth.push(rate == 0.0);
            acc.push([
                0.02 * n.next(),
                9.81 * angle.sin() + 0.02 * n.next(),
                9.81 * angle.cos() + 0.02 * n.next(),
            ]);
            gyr.push([
                rate + bias + 0.003 * n.next(),
                bias + 0.003 * n.next(),
                bias + 0.003 * n.next(),
            ]);
        }
        (acc, gyr, truth)
    }

    #[test]
    fn finds_the_rests_and_not_the_turns() {
        let (acc, gyr, truth) = session();
        let rest = rest_variance(&acc[..250], &gyr[..250]);
        let found = static_intervals(&acc, &gyr, 100.0, rest, StaticParams::default());
        assert_eq!(found.len(), 3, "{found:?}");
        let expected = [(0, 300), (500, 800), (1000, 1200)];
        for ((s, e), (ts, te)) in found.iter().zip(expected) {
            // Within half a window (25 samples) plus the ramp of the motion.
            assert!(
                (*s as i64 - ts as i64).abs() <= 40 && (*e as i64 - te as i64).abs() <= 40,
                "{found:?}"
            );
        }
        // No sample inside a motion is called static.
        for (s, e) in &found {
            assert!(
                truth[*s..*e].iter().filter(|t| !**t).count() <= 5,
                "{s}..{e}"
            );
        }
    }

    #[test]
    fn streaming_and_offline_agree_and_latency_is_half_a_window() {
        let (acc, gyr, _) = session();
        let rest = rest_variance(&acc[..250], &gyr[..250]);
        let mut d = StaticDetector::new(100.0, rest, StaticParams::default());
        assert_eq!(d.latency(), 25);
        let decisions: Vec<_> = acc
            .iter()
            .zip(&gyr)
            .filter_map(|(a, g)| d.push(*a, *g))
            .collect();
        assert_eq!(decisions[0].0, 25);
        assert_eq!(decisions.len(), acc.len() - 50);
        let offline = static_intervals(
            &acc,
            &gyr,
            100.0,
            rest,
            StaticParams {
                min_duration_s: 0.0,
                ..Default::default()
            },
        );
        let streamed: usize = decisions.iter().filter(|d| d.1).count();
        let counted: usize = offline.iter().map(|(s, e)| e - s).sum();
        assert_eq!(streamed, counted);
    }

    /// Real data: the imucal example session (a sensor held on each face, then turned 360°
    /// about each axis; raw counts, 204.8 Hz). Faces must read as static, turns must not.
    #[test]
    fn real_session_faces_are_static_and_turns_are_not() {
        let Some(session) = crate::test_data::imucal_session() else {
            return;
        };
        type Part = (String, Vec<[f64; 3]>, Vec<[f64; 3]>);
        let parts: Vec<Part> = session
            .parts
            .iter()
            .map(|(name, s, e)| {
                (
                    name.clone(),
                    session.acc[*s..*e].to_vec(),
                    session.gyr[*s..*e].to_vec(),
                )
            })
            .collect();
        let face = &parts[0];
        let rest = rest_variance(&face.1, &face.2);
        // Raw counts: the rate limit is in counts here, so only the variance test decides.
        let params = StaticParams {
            max_rate_radps: f64::INFINITY,
            min_duration_s: 0.0,
            ..Default::default()
        };
        for (name, acc, gyr) in &parts {
            let mut d = StaticDetector::new(204.8, rest, params);
            let decisions: Vec<bool> = acc
                .iter()
                .zip(gyr)
                .filter_map(|(a, g)| d.push(*a, *g))
                .map(|x| x.1)
                .collect();
            let share = decisions.iter().filter(|s| **s).count() as f64 / decisions.len() as f64;
            eprintln!("{name}: {:.0} % static", share * 100.0);
            if name.ends_with("_rot") {
                assert!(share < 0.5, "{name}: {share}");
            } else {
                assert!(share > 0.9, "{name}: {share}");
            }
        }
    }
}
