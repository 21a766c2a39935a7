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
}
