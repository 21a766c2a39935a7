//! Orientation of the pelvis from calibrated IMU samples.
//!
//! - [`filters`]: Madgwick (IMU/MARG), Mahony and BasicVQF exactly as published.
//! - [`rest`]: rest detection with gyroscope-bias estimation.
//! - [`estimator`]: the core every user of this crate runs (node, `gait orientation`, tests):
//!   a filter plus initialisation from gravity, rest bias and acceleration rejection.
#![allow(clippy::needless_range_loop)]
pub mod estimator;
pub mod filters;
pub mod rest;

pub use estimator::{Algorithm, Estimate, EstimatorConfig, ImuSample, OrientationEstimator, State};
pub use gait_model::quat;
