//! Offline gait analysis: [`pipeline`] (the nodes' cores in process), [`analyze`] (`gait analyze`)
//! and [`eval`] (`gait analyze-eval`, against reference systems).
pub mod analyze;
pub mod eval;
pub mod pipeline;
pub mod report;
