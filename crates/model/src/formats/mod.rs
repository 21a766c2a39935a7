//! The lab's JSON files, each one serde type with a version tag: written and read by the same
//! type, so a missing or misspelt field is an error that names it.
pub mod analysis;
pub mod calibration;
pub mod noise;

pub use analysis::AnalysisFile;
pub use calibration::CalibrationFile;
pub use noise::NoiseModel;
