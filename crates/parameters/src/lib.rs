//! Spatio-temporal parameters from gait events: see [`estimator`].
pub mod bout;
pub mod estimator;
pub mod pelvis;
pub mod session;
pub mod step_length;

pub use estimator::{EstimatorParams, ParameterEstimator, PelvisSample};
pub use gait_model::{Bout, Step, Stride};
