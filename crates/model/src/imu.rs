//! One IMU sample in SI units, as the orientation filter reads it.
use crate::quat::Vec3;

/// Accelerometer (specific force, m/s²), gyroscope (rad/s) and optional magnetometer (µT), in
/// the sensor's axes (or the body's, once mapped), at `t_s` seconds from the input's start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    pub t_s: f64,
    pub acc: Vec3,
    pub gyr: Vec3,
    pub mag: Option<Vec3>,
}
