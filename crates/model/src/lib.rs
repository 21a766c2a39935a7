//! The lab's shared vocabulary: what flows between the stages and what the files hold.
//!
//! - [`imu`]: an IMU sample in SI units; [`axes`]: how a sensor sits on the body;
//! - [`quat`]: quaternion maths (nalgebra);
//! - [`gait`]: contacts, turns, steps, strides, walking bouts and their statistics;
//! - [`operator`]: the trait every streaming algorithm implements;
//! - [`sequence`]: messages missing from a stream by its publisher's numbering;
//! - [`formats`]: the JSON files (analysis, calibration, noise model) as typed structs.
// Axis loops index several 3-vectors at once; iterators would hide the maths.
#![allow(clippy::needless_range_loop)]

pub mod axes;
pub mod formats;
pub mod gait;
pub mod imu;
pub mod operator;
pub mod quat;
pub mod sequence;

pub use axes::{AxesError, AxisMap};
pub use gait::{
    Bout, Curve, EventKind, GaitEvent, LeftOutBout, LeftOutReason, Side, Stat, Step, Stride, Turn,
};
pub use imu::ImuSample;
pub use operator::Operator;
pub use sequence::{RestartGaps, SequenceTracker};
