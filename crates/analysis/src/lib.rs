//! The offline tools: the nodes' cores run in process over a file, at the machine's speed.
//!
//! - [`pipeline`]: orientation → events → parameters, sample by sample;
//! - [`analyze`] (`gait analyze`; [`cohort`]: many inputs on every core), [`eval`] (`gait analyze-eval`, against reference systems),
//!   [`report`] (`gait report`);
//! - [`orientation`] (`gait orientation`, `gait orientation-eval`), [`noise`] (`gait noise`),
//!   [`calibrate`] (`gait calibrate`), [`plot`] (the Allan deviation's SVG).
// Axis loops index several 3-vectors and matrices at once; iterators would hide the maths.
#![allow(clippy::needless_range_loop)]

pub mod analyze;
pub mod calibrate;
pub mod cohort;
pub mod eval;
pub mod noise;
pub mod options;
pub mod orientation;
pub mod pipeline;
pub mod plot;
pub mod report;
pub mod tables;
