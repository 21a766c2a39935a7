//! Gait events from the pelvis's motion: see [`detector`] for the method.
pub mod detector;
pub mod early;
pub mod signal;

pub use detector::{
    Detection, DetectorCounters, DetectorParams, EventDetector, MotionSample, SideSign,
};
pub use early::{EarlyContacts, EarlyCounters, Revision};
pub use gait_model::quat::{horizontal_in_sensor, up_in_sensor, yaw_rate};
pub use gait_model::{EventKind, GaitEvent, Side, Turn};
