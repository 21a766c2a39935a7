//! `gait-calibration/1`: what `gait calibrate` writes and the calibrator node reads —
//! `calibrated = matrix · (raw − bias)` per sensor.
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CalibrationFormat {
    #[default]
    #[serde(rename = "gait-calibration/1")]
    V1,
}

/// One sensor's calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TriadCalibration {
    pub matrix: [[f64; 3]; 3],
    pub bias: [f64; 3],
    /// RMS of the fit's residuals (m/s² for the accelerometer, the gravity directions' for the
    /// gyroscope).
    pub residual_rms: f64,
    pub converged: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    pub format: CalibrationFormat,
    pub method: String,
    pub model: String,
    pub gravity_mps2: f64,
    pub sampling_rate_hz: f64,
    pub poses: usize,
    pub pose_spread: f64,
    pub accelerometer: TriadCalibration,
    pub gyroscope: TriadCalibration,
    /// `ok`, or why the session cannot give a sound calibration (then no file is written).
    pub verdict: String,
    pub warnings: Vec<String>,
}

impl CalibrationFile {
    /// Reads a file's bytes; the error names the field that is missing, unknown or malformed.
    pub fn from_slice(bytes: &[u8]) -> Result<CalibrationFile, serde_json::Error> {
        serde_json::from_slice(bytes)
    }
}
