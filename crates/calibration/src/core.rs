//! The calibrator's core (sans-IO): raw counts → SI units, calibrated, in body axes. Saturated
//! samples are flagged, never passed off as valid.
use std::collections::VecDeque;

use gait_model::AxisMap;

use crate::fong::Triad;

pub use gait_model::formats::calibration::{CalibrationFile, TriadCalibration};

/// How the sensor sits on the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mounting {
    /// Sensor axes as they are (frame "imu").
    SensorAxes,
    /// A configured mapping such as `x=up,y=right,z=forward`.
    Axes(AxisMap),
    /// Estimated from the first standing period: gravity gives the vertical (the smallest
    /// rotation that brings the measured gravity onto +z; heading is left as mounted).
    EstimateVertical,
}

/// A standing period long enough to estimate the vertical, seconds.
pub const STANDING_S: f64 = 2.0;
/// Seconds of samples held while waiting for it; beyond this the oldest are dropped (and counted).
pub const MAX_HELD_S: f64 = 30.0;
/// The rate assumed for a sample that does not say its own (the LSM9DS1's 238 Hz ODR).
pub const DEFAULT_ODR_HZ: f64 = 238.0;

/// One sample as the sensor counts it, with the scale of each count.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RawSample {
    pub acc: [i32; 3],
    pub gyr: [i32; 3],
    pub mag: Option<[i32; 3]>,
    pub acc_mps2_per_count: f64,
    pub gyr_radps_per_count: f64,
    pub mag_ut_per_count: f64,
    /// The sensor's output data rate, Hz (0: unknown, taken as [`DEFAULT_ODR_HZ`]).
    pub odr_hz: f64,
}

/// One sample in SI units, calibrated, in body axes (or sensor axes with
/// [`Mounting::SensorAxes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibratedSample {
    pub acc_mps2: [f64; 3],
    pub gyr_radps: [f64; 3],
    pub mag_ut: Option<[f64; 3]>,
    /// A count at the end of the accelerometer's (gyroscope's) range: the value is clipped.
    pub acc_saturated: bool,
    pub gyr_saturated: bool,
}

/// The calibrator. `T` is whatever the caller needs back with each sample (the node: the
/// message's header), since samples may be held before they are converted.
pub struct CalibratorCore<T> {
    acc: Triad,
    gyr: Triad,
    mounting: Mounting,
    rotation: Option<nalgebra::Matrix3<f64>>,
    held: VecDeque<(RawSample, T)>,
    standing: (usize, nalgebra::Vector3<f64>),
    /// Samples dropped while no standing period had been found.
    pub dropped: u64,
}

impl<T> CalibratorCore<T> {
    /// `calibration` None = SI conversion only (identity calibration).
    pub fn new(calibration: Option<&CalibrationFile>, mounting: Mounting) -> Self {
        let (acc, gyr) = match calibration {
            Some(c) => (
                Triad {
                    matrix: c.accelerometer.matrix,
                    bias: c.accelerometer.bias,
                },
                Triad {
                    matrix: c.gyroscope.matrix,
                    bias: c.gyroscope.bias,
                },
            ),
            None => (Triad::IDENTITY, Triad::IDENTITY),
        };
        CalibratorCore {
            acc,
            gyr,
            mounting,
            rotation: None,
            held: VecDeque::new(),
            standing: (0, nalgebra::Vector3::zeros()),
            dropped: 0,
        }
    }

    /// Whether the output is in body axes (else in the sensor's own).
    pub fn in_body_axes(&self) -> bool {
        self.mounting != Mounting::SensorAxes
    }

    /// The estimated sensor → body rotation (with `Mounting::EstimateVertical`), once known.
    pub fn rotation(&self) -> Option<nalgebra::Matrix3<f64>> {
        self.rotation
    }

    /// Adds a raw sample; appends to `out` the calibrated samples ready to publish (with
    /// `EstimateVertical`, nothing until a standing period has fixed the vertical, then all
    /// held samples at once).
    pub fn push(&mut self, raw: RawSample, tag: T, out: &mut Vec<(CalibratedSample, T)>) {
        if self.mounting != Mounting::EstimateVertical || self.rotation.is_some() {
            out.push((self.convert(&raw), tag));
            return;
        }
        let si = |c: [i32; 3], k: f64| [c[0] as f64 * k, c[1] as f64 * k, c[2] as f64 * k];
        let a = nalgebra::Vector3::from(self.acc.apply(si(raw.acc, raw.acc_mps2_per_count)));
        let w = nalgebra::Vector3::from(self.gyr.apply(si(raw.gyr, raw.gyr_radps_per_count)));
        let still = (a.norm() - crate::fong::STANDARD_GRAVITY).abs() < 0.5 && w.norm() < 0.1;
        self.standing = if still {
            (self.standing.0 + 1, self.standing.1 + a)
        } else {
            (0, nalgebra::Vector3::zeros())
        };
        let odr = if raw.odr_hz > 0.0 {
            raw.odr_hz
        } else {
            DEFAULT_ODR_HZ
        };
        self.held.push_back((raw, tag));
        if self.held.len() as f64 > MAX_HELD_S * odr {
            self.held.pop_front();
            self.dropped += 1;
        }
        if (self.standing.0 as f64) < STANDING_S * odr {
            return;
        }
        let up = self.standing.1.normalize();
        let rotation = nalgebra::UnitQuaternion::rotation_between(&up, &nalgebra::Vector3::z())
            .unwrap_or_else(|| {
                nalgebra::UnitQuaternion::from_axis_angle(
                    &nalgebra::Vector3::x_axis(),
                    std::f64::consts::PI,
                )
            });
        self.rotation = Some(*rotation.to_rotation_matrix().matrix());
        while let Some((raw, tag)) = self.held.pop_front() {
            out.push((self.convert(&raw), tag));
        }
    }

    fn convert(&self, raw: &RawSample) -> CalibratedSample {
        let si = |c: [i32; 3], k: f64| [c[0] as f64 * k, c[1] as f64 * k, c[2] as f64 * k];
        let to_body = |v: [f64; 3]| match (&self.mounting, &self.rotation) {
            (Mounting::Axes(m), _) => m.apply(v),
            (Mounting::EstimateVertical, Some(r)) => {
                let b = r * nalgebra::Vector3::from(v);
                [b.x, b.y, b.z]
            }
            _ => v,
        };
        let saturated = |c: [i32; 3]| {
            c.iter()
                .any(|&x| x >= i16::MAX as i32 || x <= i16::MIN as i32)
        };
        CalibratedSample {
            acc_mps2: to_body(self.acc.apply(si(raw.acc, raw.acc_mps2_per_count))),
            gyr_radps: to_body(self.gyr.apply(si(raw.gyr, raw.gyr_radps_per_count))),
            mag_ut: raw.mag.map(|m| to_body(si(m, raw.mag_ut_per_count))),
            acc_saturated: saturated(raw.acc),
            gyr_saturated: saturated(raw.gyr),
        }
    }
}

/// The LSM9DS1's temperature (OUT_TEMP: 16 counts/°C, 0 = 25 °C), °C.
pub fn temperature_c(counts: i32) -> f64 {
    25.0 + counts as f64 / 16.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(acc: [i32; 3], gyr: [i32; 3]) -> RawSample {
        RawSample {
            acc,
            gyr,
            acc_mps2_per_count: 0.001,
            gyr_radps_per_count: 0.0001,
            ..Default::default()
        }
    }

    fn one(core: &mut CalibratorCore<u64>, r: RawSample, tag: u64) -> (CalibratedSample, u64) {
        let mut out = Vec::new();
        core.push(r, tag, &mut out);
        out.remove(0)
    }

    #[test]
    fn applies_calibration_then_axes_and_flags_saturation() {
        let triad = |matrix, bias| TriadCalibration {
            matrix,
            bias,
            residual_rms: 0.0,
            converged: true,
        };
        let cal = CalibrationFile {
            format: Default::default(),
            method: String::new(),
            model: String::new(),
            gravity_mps2: 9.81,
            sampling_rate_hz: 238.0,
            poses: 12,
            pose_spread: 1.0,
            accelerometer: triad(
                [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                [0.1, 0.0, 0.0],
            ),
            gyroscope: triad(
                [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                [0.0, 0.0, 0.5],
            ),
            verdict: "ok".into(),
            warnings: Vec::new(),
        };
        let axes: AxisMap = "x=up,y=right,z=forward".parse().unwrap();
        let mut core = CalibratorCore::new(Some(&cal), Mounting::Axes(axes));
        let (out, tag) = one(&mut core, raw([9810, 0, 0], [0, 0, 10000]), 7);
        let a = out.acc_mps2;
        // x: 2 * (9.81 - 0.1) = 19.42 on the sensor's x, which points up.
        assert!((a[2] - 19.42).abs() < 1e-9 && a[0].abs() < 1e-12, "{a:?}");
        let g = out.gyr_radps;
        assert!(
            (g[0] - 0.5).abs() < 1e-12,
            "sensor z (forward) = 1.0 - 0.5 bias: {g:?}"
        );
        assert_eq!(tag, 7);
        assert!(core.in_body_axes());
        assert!(!out.gyr_saturated);
        let (sat, _) = one(&mut core, raw([0, 0, 32767], [0, 0, 0]), 8);
        assert!(sat.acc_saturated);
    }

    #[test]
    fn the_vertical_is_estimated_from_standing() {
        let mut core = CalibratorCore::new(None, Mounting::EstimateVertical);
        // Mounted tilted: gravity reads on x and z; moving first, then standing.
        let mut out = Vec::new();
        for i in 0..1000 {
            let moving = i < 200;
            let g = if moving {
                [3000, 4000, 2000]
            } else {
                [6937, 0, 6937]
            };
            let mut r = raw(g, [0, 0, if moving { 5000 } else { 0 }]);
            r.odr_hz = 238.0;
            core.push(r, i, &mut out);
        }
        assert_eq!(
            out.len(),
            1000,
            "held samples are all published once the vertical is known"
        );
        assert!(out.iter().enumerate().all(|(i, (_, tag))| *tag == i));
        let last = out.last().unwrap().0.acc_mps2;
        assert!(
            last[0].abs() < 1e-6 && last[1].abs() < 1e-6 && (last[2] - 9.81).abs() < 0.01,
            "{last:?}"
        );
    }
}
