//! `gait-noise-model/1`: a unit's noise terms (what `gait noise --model` writes), which the
//! orientation filter reads to set Madgwick's gain.
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum NoiseModelFormat {
    #[default]
    #[serde(rename = "gait-noise-model/1")]
    V1,
}

/// Noise terms read off an Allan deviation curve (`None` where the curve has no such part).
/// Fields in alphabetical order, as the file has them.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseTerms {
    /// Bias instability B: the flat floor of the curve is 0.664·B (unit).
    pub bias_instability: Option<f64>,
    /// The curve's own minimum and where it is (the graphical reading of the floor).
    pub minimum_deviation: Option<f64>,
    pub minimum_tau_s: Option<f64>,
    /// Angle/velocity random walk N: the slope −½ line N/√τ at τ = 1 s (unit·√s).
    pub random_walk: Option<f64>,
    /// Rate/acceleration random walk K: the slope +½ line K·√(τ/3) at τ = 3 s (unit/√s).
    pub rate_random_walk: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseModel {
    pub acc_bias_instability_mps2: Option<f64>,
    pub acc_vrw_mps_per_sqrt_s: Option<f64>,
    /// Per-sample white-noise σ of the accelerometer and gyroscope at `sampling_rate_hz`.
    pub acc_white_noise_mps2: Option<f64>,
    pub axes: BTreeMap<String, NoiseTerms>,
    pub format: NoiseModelFormat,
    pub gyr_arw_rad_per_sqrt_s: Option<f64>,
    pub gyr_bias_instability_radps: Option<f64>,
    pub gyr_rrw_radps_per_sqrt_s: Option<f64>,
    pub gyr_white_noise_radps: Option<f64>,
    /// Madgwick's β = √(3/4) · the gyroscope's white-noise σ.
    pub madgwick_beta: Option<f64>,
    pub sampling_rate_hz: f64,
}

impl NoiseModel {
    /// Reads a file's bytes; the error names the field that is missing, unknown or malformed.
    pub fn from_slice(bytes: &[u8]) -> Result<NoiseModel, serde_json::Error> {
        serde_json::from_slice(bytes)
    }
}
