//! Gait events from the pelvis's motion: see [`detector`] for the method.
pub mod detector;
pub mod signal;

pub mod node;

pub use detector::{
    Detection, DetectorCounters, DetectorParams, EventDetector, EventKind, GaitEvent, MotionSample,
    Side, Turn, up_in_sensor, yaw_rate,
};
