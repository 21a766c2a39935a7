//! Conversions between `google.protobuf.Timestamp` and Unix-epoch nanoseconds.
use prost_types::Timestamp;

/// Timestamp of `ns` nanoseconds since the Unix epoch.
pub fn timestamp_from_ns(ns: u64) -> Timestamp {
    Timestamp {
        seconds: (ns / 1_000_000_000) as i64,
        nanos: (ns % 1_000_000_000) as i32,
    }
}

/// Nanoseconds since the Unix epoch, or `None` for a time before 1970 or an invalid timestamp.
pub fn ns_from_timestamp(t: &Timestamp) -> Option<u64> {
    if t.seconds < 0 || !(0..1_000_000_000).contains(&t.nanos) {
        return None;
    }
    (t.seconds as u64)
        .checked_mul(1_000_000_000)?
        .checked_add(t.nanos as u64)
}

/// Seconds since the Unix epoch as a float (for arithmetic on stamps).
pub fn seconds_from_timestamp(t: &Timestamp) -> f64 {
    t.seconds as f64 + t.nanos as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let ns = 1_765_000_000_123_456_789;
        assert_eq!(ns_from_timestamp(&timestamp_from_ns(ns)), Some(ns));
        assert_eq!(
            ns_from_timestamp(&Timestamp {
                seconds: -1,
                nanos: 0
            }),
            None
        );
    }
}
