//! Rest detection and gyroscope-bias estimation at rest (the remedy the thesis names for its
//! 0.39 rad static error). Detection as in VQF (Laidig & Seel 2023): the gyroscope and the
//! accelerometer are low-pass filtered (τ = 0.5 s); the unit is at rest when, for at least
//! 1.5 s, every sample stays within 2 °/s and 0.5 m/s² of its low-passed value and the low-passed
//! rate is below the bias limit. At rest the bias follows the low-passed rate with a first-order
//! filter (τ_bias); in motion it is held.
use crate::filters::{LowPass3, gain_from_tau};
use crate::quat::Vec3;

#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct RestParams {
    pub filter_tau_s: f64,
    pub gyr_threshold_dps: f64,
    pub acc_threshold_mps2: f64,
    pub min_duration_s: f64,
    /// Largest bias believed (a larger steady rate is a real rotation).
    pub bias_limit_dps: f64,
    pub bias_tau_s: f64,
}

impl Default for RestParams {
    fn default() -> Self {
        RestParams {
            filter_tau_s: 0.5,
            gyr_threshold_dps: 2.0,
            acc_threshold_mps2: 0.5,
            min_duration_s: 1.5,
            bias_limit_dps: 2.0,
            bias_tau_s: 2.0,
        }
    }
}

#[derive(Debug, Clone)]
pub struct RestBiasEstimator {
    params: RestParams,
    ts: f64,
    gyr_lp: LowPass3,
    acc_lp: LowPass3,
    rest_time_s: f64,
    pub at_rest: bool,
    pub bias: Vec3,
    k_bias: f64,
}

impl RestBiasEstimator {
    pub fn new(params: RestParams, ts: f64) -> Self {
        RestBiasEstimator {
            params,
            ts,
            gyr_lp: LowPass3::new(params.filter_tau_s, ts),
            acc_lp: LowPass3::new(params.filter_tau_s, ts),
            rest_time_s: 0.0,
            at_rest: false,
            bias: Vec3::zeros(),
            k_bias: gain_from_tau(params.bias_tau_s, ts),
        }
    }

    /// Starts from a known bias (e.g. the mean rate of a still start).
    pub fn set_bias(&mut self, bias: Vec3) {
        self.bias = bias;
    }

    /// Feeds one sample; returns the bias to subtract from this sample.
    pub fn push(&mut self, gyr: &Vec3, acc: &Vec3) -> Vec3 {
        let p = &self.params;
        let gyr_lp = self.gyr_lp.push(gyr);
        let acc_lp = self.acc_lp.push(acc);
        let gyr_th = p.gyr_threshold_dps.to_radians();
        let limit = p.bias_limit_dps.to_radians();
        let still = (gyr - gyr_lp).norm_squared() < gyr_th * gyr_th
            && (acc - acc_lp).norm_squared() < p.acc_threshold_mps2 * p.acc_threshold_mps2
            && gyr_lp.amax() <= limit;
        if still {
            self.rest_time_s += self.ts;
        } else {
            self.rest_time_s = 0.0;
        }
        self.at_rest = self.rest_time_s >= p.min_duration_s;
        if self.at_rest {
            self.bias += self.k_bias * (gyr_lp - self.bias);
        }
        self.bias
    }
}
