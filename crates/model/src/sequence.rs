//! Messages missing from a stream by its publisher's numbering (`header.seq`, MCAP's
//! `sequence`): what a subscriber, the recorder and `gait info` or `gait recover` count.
use std::collections::HashMap;

/// Counts missing sequence numbers per key. A sequence that goes backwards is a restarted
/// publisher: tracking starts again from it.
#[derive(Debug, Default)]
pub struct SequenceTracker {
    next: HashMap<String, u64>,
    /// Messages missing per key (keys with none are absent).
    missing_by_key: HashMap<String, u64>,
    /// Times a key's sequence went back (its publisher restarted: what it did not compute while
    /// it was down is lost upstream, and the restart must show).
    pub resets: u64,
    /// Places where messages were missing, and how many in all.
    pub gaps: u64,
    pub missing: u64,
}

impl SequenceTracker {
    /// Returns how many messages are missing before `seq` on `key`.
    pub fn observe(&mut self, key: &str, seq: u64) -> u64 {
        let missing = match self.next.get(key) {
            Some(&expected) if seq > expected => seq - expected,
            // Back by more than a repeated message.
            Some(&expected) if seq.wrapping_add(1) < expected => {
                self.resets += 1;
                0
            }
            _ => 0,
        };
        if missing > 0 {
            self.gaps += 1;
            self.missing += missing;
            *self.missing_by_key.entry(key.to_owned()).or_default() += missing;
        }
        match self.next.get_mut(key) {
            Some(next) => *next = seq.wrapping_add(1),
            None => {
                self.next.insert(key.to_owned(), seq.wrapping_add(1));
            }
        }
        missing
    }

    /// Messages missing per key, for the keys that miss some.
    pub fn missing_by_key(&self) -> impl Iterator<Item = (&str, u64)> {
        self.missing_by_key.iter().map(|(k, &n)| (k.as_str(), n))
    }
}

/// Samples of a regularly sampled stream lost while its publisher was down: its numbering
/// starts again, the sample clock (the stamps) does not, so the stamps' gap across the
/// restart, in sample periods, is what was never published. (Within one publisher's life its
/// numbering counts the losses: [`SequenceTracker`].)
#[derive(Debug, Default)]
pub struct RestartGaps {
    last: Option<(u64, u64)>,
    /// Restarts seen, and the samples missing at them in all.
    pub restarts: u64,
    pub missing: u64,
}

impl RestartGaps {
    /// A sample numbered `seq`, stamped `stamp_ns`, of a stream at `rate_hz`: the samples
    /// missing just before it if its publisher restarted (0 otherwise, or if it cannot say).
    pub fn observe(&mut self, seq: u64, stamp_ns: u64, rate_hz: f64) -> u64 {
        let Some((last_seq, last_stamp)) = self.last.replace((seq, stamp_ns)) else {
            return 0;
        };
        // Back by more than a repeated message: the tracker's reset.
        if seq >= last_seq {
            return 0;
        }
        self.restarts += 1;
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return 0;
        }
        // A cast saturates: a wild stamp cannot overflow the count.
        let periods = (stamp_ns.saturating_sub(last_stamp) as f64 * rate_hz / 1e9).round();
        let missing = (periods - 1.0).max(0.0) as u64;
        self.missing = self.missing.saturating_add(missing);
        missing
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_gaps_are_counted_per_key() {
        let mut t = SequenceTracker::default();
        assert_eq!(t.observe("a", 0), 0);
        assert_eq!(t.observe("a", 1), 0);
        assert_eq!(t.observe("a", 5), 3);
        assert_eq!(t.observe("b", 7), 0, "first message of a key is no gap");
        assert_eq!(t.observe("a", 6), 0);
        assert_eq!(t.observe("a", 6), 0, "a repeated message is no restart");
        assert_eq!(t.resets, 0);
        assert_eq!(t.observe("a", 0), 0, "publisher restart");
        assert_eq!(t.resets, 1);
        assert_eq!(t.observe("a", 2), 1);
        assert_eq!((t.gaps, t.missing), (2, 4));
        assert_eq!(t.missing_by_key().collect::<Vec<_>>(), [("a", 4)]);
    }

    #[test]
    fn samples_lost_at_a_restart_are_the_stamps_gap() {
        let mut g = RestartGaps::default();
        let ms = 1_000_000;
        // 100 Hz: samples 0..3, the publisher restarts, its first sample is the device's 53rd.
        for seq in 0..4 {
            assert_eq!(g.observe(seq, 1_000 * ms + seq * 10 * ms, 100.0), 0);
        }
        assert_eq!(g.observe(3, 1_030 * ms, 100.0), 0, "a repeated message");
        assert_eq!(g.observe(0, 1_530 * ms, 100.0), 49, "samples 4..52");
        assert_eq!(g.observe(1, 1_540 * ms, 100.0), 0);
        assert_eq!(g.observe(9, 1_620 * ms, 100.0), 0, "a gap in its numbering");
        // Jitter of the stamps rounds away; a stamp going back or no rate counts no sample.
        assert_eq!(g.observe(0, 1_650 * ms + 2 * ms, 100.0), 2);
        assert_eq!(g.observe(5, 1_700 * ms, 100.0), 0);
        assert_eq!(g.observe(0, 10 * ms, 100.0), 0);
        assert_eq!(g.observe(1, 20 * ms, 100.0), 0);
        assert_eq!(g.observe(0, 40 * ms, f64::NAN), 0);
        assert_eq!((g.restarts, g.missing), (4, 51));
    }
}
