//! The streams of the bus, each with the one message type it carries. Keys are
//! `gait/<device>/<stream>` (no leading slash), e.g. `gait/lb01/imu/raw`; a node's status is on
//! `gait/<device>/status/<node>`.
use std::marker::PhantomData;

use crate::{foxglove, v1};

/// The first segment of every key.
pub const ROOT: &str = "gait";

/// A stream and the message type on it.
pub struct Topic<T> {
    stream: &'static str,
    _message: PhantomData<fn() -> T>,
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Topic<T> {}

impl<T: prost::Name> Topic<T> {
    pub const fn new(stream: &'static str) -> Self {
        Topic {
            stream,
            _message: PhantomData,
        }
    }

    /// The stream under the device, e.g. `imu/raw`.
    pub fn stream(&self) -> &'static str {
        self.stream
    }

    /// The key of this stream of `device`, e.g. `gait/lb01/imu/raw`.
    pub fn key(&self, device: &str) -> String {
        key(device, self.stream)
    }

    /// The fully qualified name of the message type, e.g. `gait.v1.ImuRaw`.
    pub fn schema(&self) -> String {
        T::full_name()
    }
}

/// The key of `stream` of `device`.
pub fn key(device: &str, stream: &str) -> String {
    format!("{ROOT}/{device}/{stream}")
}

/// The key of the status of node `node` of `device`.
pub fn status_key(device: &str, node: &str) -> String {
    key(device, &format!("status/{node}"))
}

/// Raw counts from the serial bridge.
pub const IMU_RAW: Topic<v1::ImuRaw> = Topic::new("imu/raw");
/// The sensor unit's identity and configuration (serial bridge).
pub const DEVICE: Topic<v1::DeviceInfo> = Topic::new("device");
/// SI units, calibrated, body axes (calibrator, `gait import`).
pub const IMU_CALIBRATED: Topic<v1::ImuCalibrated> = Topic::new("imu/calibrated");
/// The calibration in use (calibrator).
pub const CALIBRATION: Topic<v1::Calibration> = Topic::new("calibration");
/// The pelvis's orientation, angles and earth-frame acceleration (orientation filter).
pub const ORIENTATION: Topic<v1::Orientation> = Topic::new("orientation");
/// world → pelvis for Foxglove's 3D panel (orientation filter).
pub const TF: Topic<foxglove::FrameTransform> = Topic::new("tf");
/// Initial and final contacts (event detector).
pub const EVENTS: Topic<v1::GaitEvent> = Topic::new("events");
/// Initial contacts within a second, provisional until a final one on `events` names them
/// (event detector).
pub const EARLY_EVENTS: Topic<v1::GaitEvent> = Topic::new("events/early");
/// How far the event detector has decided its input (every 0.5 s of stream time).
pub const EVENTS_PROGRESS: Topic<v1::Progress> = Topic::new("events/progress");
/// Turns (event detector).
pub const TURNS: Topic<v1::Turn> = Topic::new("turns");
/// Steps, strides and walking bouts (parameter estimator).
pub const STEPS: Topic<v1::Step> = Topic::new("steps");
pub const STRIDES: Topic<v1::Stride> = Topic::new("strides");
pub const BOUTS: Topic<v1::WalkingBout> = Topic::new("bouts");

/// Every stream (stream, message type) of the graph, for the launcher's check.
pub fn all() -> Vec<(&'static str, String)> {
    vec![
        (IMU_RAW.stream(), IMU_RAW.schema()),
        (DEVICE.stream(), DEVICE.schema()),
        (IMU_CALIBRATED.stream(), IMU_CALIBRATED.schema()),
        (CALIBRATION.stream(), CALIBRATION.schema()),
        (ORIENTATION.stream(), ORIENTATION.schema()),
        (TF.stream(), TF.schema()),
        (EVENTS.stream(), EVENTS.schema()),
        (EARLY_EVENTS.stream(), EARLY_EVENTS.schema()),
        (EVENTS_PROGRESS.stream(), EVENTS_PROGRESS.schema()),
        (TURNS.stream(), TURNS.schema()),
        (STEPS.stream(), STEPS.schema()),
        (STRIDES.stream(), STRIDES.schema()),
        (BOUTS.stream(), BOUTS.schema()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_schemas() {
        assert_eq!(IMU_RAW.key("lb01"), "gait/lb01/imu/raw");
        assert_eq!(IMU_RAW.schema(), "gait.v1.ImuRaw");
        assert_eq!(TF.schema(), "foxglove.FrameTransform");
        assert_eq!(status_key("lb01", "recorder"), "gait/lb01/status/recorder");
        for (_, schema) in all() {
            assert!(crate::is_known(&schema), "{schema}");
        }
    }
}
