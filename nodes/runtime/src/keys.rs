//! Key expressions: `gait/<device>/<stream>`, no leading slash; status on `gait/<device>/status/<node>`.
//! The streams and their message types are `gait_schemas::topics`.
use crate::BusError;

pub use gait_schemas::topics::{ROOT, key as stream, status_key as status};

/// Device ids go into key expressions and file names, so they are short, lowercase and opaque:
/// `[a-z0-9_-]{1,32}`. This also keeps a patient's name from becoming a key.
pub fn check_device_id(device: &str) -> Result<(), BusError> {
    let ok = !device.is_empty()
        && device.len() <= 32
        && device
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_');
    if ok {
        Ok(())
    } else {
        Err(BusError::KeyExpr(
            device.to_owned(),
            "a device id is 1-32 characters of a-z, 0-9, '-' or '_' (an opaque code such as lb01, never a name)".into(),
        ))
    }
}

/// Whether a key names a source IMU stream (what a replay republishes by default).
pub fn is_source_stream(key: &str) -> bool {
    key.ends_with("/imu/raw")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys() {
        assert_eq!(stream("lb01", "imu/raw"), "gait/lb01/imu/raw");
        assert_eq!(status("lb01", "recorder"), "gait/lb01/status/recorder");
        assert!(check_device_id("lb01").is_ok());
        assert!(check_device_id("Maria Lopez").is_err());
        assert!(check_device_id("").is_err());
        assert!(check_device_id("a/b").is_err());
    }
}
