//! Orientation of the pelvis from calibrated IMU samples.
//!
//! - [`filters`]: Madgwick (IMU/MARG), Mahony and BasicVQF exactly as published.
//! - [`rest`]: rest detection with gyroscope-bias estimation.
//! - [`estimator`]: the core every user of this crate runs (node, `gait orientation`, tests):
//!   a filter plus initialisation from gravity, rest bias and acceleration rejection.
//! - [`offline`]: `gait orientation` (per-sample quaternions to CSV) and `gait orientation-eval`
//!   (BROAD-style inclination/heading errors against an optical reference).
//! - [`node`]: the orientation-filter node on the bus.
#![allow(clippy::needless_range_loop)]
pub mod estimator;
pub mod filters;
pub mod node;
pub mod offline;
pub mod quat;
pub mod rest;

pub use estimator::{Algorithm, Estimate, EstimatorConfig, ImuSample, OrientationEstimator, State};
