//! Publishing recorded or imported messages with their original timing, scaled by a rate.
use std::time::{Duration, Instant};

/// Maps message times (ns) to wall-clock deadlines: the first message goes out at once, each
/// later one when `(t - t_first) / rate` has elapsed. `rate` 0 (or infinite) = as fast as possible.
/// Times that go backwards are sent at once (never a negative sleep).
#[derive(Debug)]
pub struct Pacer {
    rate: f64,
    origin: Option<(u64, Instant)>,
}

impl Pacer {
    pub fn new(rate: f64) -> Pacer {
        Pacer { rate, origin: None }
    }

    /// How long to wait, from `now`, before sending a message stamped `t_ns`.
    pub fn delay(&mut self, t_ns: u64, now: Instant) -> Duration {
        if !(self.rate.is_finite() && self.rate > 0.0) {
            return Duration::ZERO;
        }
        let (t0, start) = *self.origin.get_or_insert((t_ns, now));
        let offset_s = t_ns.saturating_sub(t0) as f64 * 1e-9 / self.rate;
        (start + Duration::from_secs_f64(offset_s)).saturating_duration_since(now)
    }

    /// Waits until the message stamped `t_ns` is due.
    pub async fn wait(&mut self, t_ns: u64) {
        let delay = self.delay(t_ns, Instant::now());
        if !delay.is_zero() {
            tokio::time::sleep(delay).await;
        }
    }

    /// Starts a new pass (e.g. `--loop`): the next message is again due at once.
    pub fn restart(&mut self) {
        self.origin = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_offsets_by_rate() {
        let now = Instant::now();
        let mut p = Pacer::new(2.0);
        assert_eq!(p.delay(5_000_000_000, now), Duration::ZERO);
        assert_eq!(p.delay(6_000_000_000, now), Duration::from_millis(500));
        assert_eq!(
            p.delay(4_000_000_000, now),
            Duration::ZERO,
            "time going back"
        );
        let mut fast = Pacer::new(0.0);
        assert_eq!(fast.delay(1, now), Duration::ZERO);
        assert_eq!(fast.delay(10_000_000_000, now), Duration::ZERO);
    }
}
