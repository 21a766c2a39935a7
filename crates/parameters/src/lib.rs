//! Spatio-temporal parameters from gait events: see [`estimator`].
pub mod estimator;
pub mod session;

pub use estimator::{EstimatorParams, ParameterEstimator, PelvisSample};
pub use gait_model::{Bout, Step, Stride};
