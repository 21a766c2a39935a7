//! Spatio-temporal parameters from gait events: see [`estimator`].
pub mod estimator;
pub mod node;
pub mod session;

pub use estimator::{Bout, EstimatorParams, ParameterEstimator, PelvisSample, Step, Stride};
