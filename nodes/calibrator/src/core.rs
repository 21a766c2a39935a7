//! The calibrator's core (sans-IO): ImuRaw (counts) → ImuCalibrated (SI, calibrated, in body
//! axes). Saturated samples keep their flags: they are marked, never passed off as valid.
use gait_import::AxisMap;
use gait_schemas::foxglove::Vector3;
use gait_schemas::v1::{Header, ImuCalibrated, ImuFlag, ImuRaw};

use crate::fong::Triad;

#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
pub struct TriadFile {
    pub matrix: [[f64; 3]; 3],
    pub bias: [f64; 3],
}

/// The part of a `gait-calibration/1` file the calibrator needs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
pub struct CalibrationFile {
    pub accelerometer: TriadFile,
    pub gyroscope: TriadFile,
}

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
/// Samples held while waiting for it; beyond this the oldest are dropped (and counted).
pub const MAX_HELD: usize = 238 * 30;

pub struct CalibratorCore {
    acc: Triad,
    gyr: Triad,
    mounting: Mounting,
    rotation: Option<nalgebra::Matrix3<f64>>,
    calibration_id: String,
    held: std::collections::VecDeque<ImuRaw>,
    standing: (usize, nalgebra::Vector3<f64>),
    /// Samples dropped while no standing period had been found.
    pub dropped: u64,
}

fn vector(v: [f64; 3]) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

impl CalibratorCore {
    /// `calibration` None = SI conversion only (identity calibration).
    pub fn new(
        calibration: Option<&CalibrationFile>,
        mounting: Mounting,
        calibration_id: &str,
    ) -> Self {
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
            calibration_id: calibration_id.to_owned(),
            held: Default::default(),
            standing: (0, nalgebra::Vector3::zeros()),
            dropped: 0,
        }
    }

    /// The estimated sensor → body rotation (with `Mounting::EstimateVertical`), once known.
    pub fn rotation(&self) -> Option<nalgebra::Matrix3<f64>> {
        self.rotation
    }

    /// Adds a raw sample; returns the calibrated samples ready to publish (with
    /// `EstimateVertical`, nothing until a standing period has fixed the vertical, then all
    /// held samples at once).
    pub fn push(&mut self, raw: &ImuRaw) -> Vec<ImuCalibrated> {
        if self.mounting != Mounting::EstimateVertical || self.rotation.is_some() {
            return vec![self.convert(raw)];
        }
        let si = |c: [i32; 3], k: f64| [c[0] as f64 * k, c[1] as f64 * k, c[2] as f64 * k];
        let a = nalgebra::Vector3::from(self.acc.apply(si(
            [raw.acc_x, raw.acc_y, raw.acc_z],
            raw.acc_mps2_per_count,
        )));
        let w = nalgebra::Vector3::from(self.gyr.apply(si(
            [raw.gyr_x, raw.gyr_y, raw.gyr_z],
            raw.gyr_radps_per_count,
        )));
        let still = (a.norm() - crate::fong::STANDARD_GRAVITY).abs() < 0.5 && w.norm() < 0.1;
        self.standing = if still {
            (self.standing.0 + 1, self.standing.1 + a)
        } else {
            (0, nalgebra::Vector3::zeros())
        };
        self.held.push_back(raw.clone());
        if self.held.len() > MAX_HELD {
            self.held.pop_front();
            self.dropped += 1;
        }
        let odr = if raw.odr_hz > 0.0 {
            raw.odr_hz as f64
        } else {
            238.0
        };
        if (self.standing.0 as f64) < STANDING_S * odr {
            return Vec::new();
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
        let held: Vec<ImuRaw> = self.held.drain(..).collect();
        held.iter().map(|r| self.convert(r)).collect()
    }

    fn convert(&self, raw: &ImuRaw) -> ImuCalibrated {
        let (a, g) = (raw.acc_mps2_per_count, raw.gyr_radps_per_count);
        let acc_si = [
            raw.acc_x as f64 * a,
            raw.acc_y as f64 * a,
            raw.acc_z as f64 * a,
        ];
        let gyr_si = [
            raw.gyr_x as f64 * g,
            raw.gyr_y as f64 * g,
            raw.gyr_z as f64 * g,
        ];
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
        let mut flags = raw.flags;
        if saturated([raw.acc_x, raw.acc_y, raw.acc_z]) {
            flags |= ImuFlag::AccSaturated as u32;
        }
        if saturated([raw.gyr_x, raw.gyr_y, raw.gyr_z]) {
            flags |= ImuFlag::GyrSaturated as u32;
        }
        let m = raw.mag_ut_per_count;
        let header = raw.header.as_ref();
        ImuCalibrated {
            header: Some(Header {
                stamp: header.and_then(|h| h.stamp),
                seq: 0,
                device_id: header.map(|h| h.device_id.clone()).unwrap_or_default(),
                frame_id: if self.mounting == Mounting::SensorAxes {
                    "imu"
                } else {
                    "pelvis"
                }
                .to_owned(),
            }),
            acc_mps2: Some(vector(to_body(self.acc.apply(acc_si)))),
            gyr_radps: Some(vector(to_body(self.gyr.apply(gyr_si)))),
            has_mag: raw.has_mag,
            mag_ut: raw.has_mag.then(|| {
                vector(to_body([
                    raw.mag_x as f64 * m,
                    raw.mag_y as f64 * m,
                    raw.mag_z as f64 * m,
                ]))
            }),
            has_temperature: raw.has_temperature,
            temperature_c: gait_sensor_protocol_temperature(raw.temperature),
            calibration_id: self.calibration_id.clone(),
            source_seq: header.map_or(0, |h| h.seq),
            flags,
        }
    }
}

/// LSM9DS1 OUT_TEMP: 16 counts/°C, 0 = 25 °C.
fn gait_sensor_protocol_temperature(counts: i32) -> f64 {
    25.0 + counts as f64 / 16.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(acc: [i32; 3], gyr: [i32; 3]) -> ImuRaw {
        ImuRaw {
            acc_x: acc[0],
            acc_y: acc[1],
            acc_z: acc[2],
            gyr_x: gyr[0],
            gyr_y: gyr[1],
            gyr_z: gyr[2],
            acc_mps2_per_count: 0.001,
            gyr_radps_per_count: 0.0001,
            header: Some(Header {
                seq: 7,
                ..Default::default()
            }),
            ..Default::default()
        }
    }

    #[test]
    fn applies_calibration_then_axes_and_flags_saturation() {
        let cal = CalibrationFile {
            accelerometer: TriadFile {
                matrix: [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                bias: [0.1, 0.0, 0.0],
            },
            gyroscope: TriadFile {
                matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                bias: [0.0, 0.0, 0.5],
            },
        };
        let axes: AxisMap = "x=up,y=right,z=forward".parse().unwrap();
        let mut core = CalibratorCore::new(Some(&cal), Mounting::Axes(axes), "c1");
        let out = core.push(&raw([9810, 0, 0], [0, 0, 10000])).remove(0);
        let a = out.acc_mps2.unwrap();
        // x: 2 * (9.81 - 0.1) = 19.42 on the sensor's x, which points up.
        assert!((a.z - 19.42).abs() < 1e-9 && a.x.abs() < 1e-12, "{a:?}");
        let g = out.gyr_radps.unwrap();
        assert!(
            (g.x - 0.5).abs() < 1e-12,
            "sensor z (forward) = 1.0 - 0.5 bias: {g:?}"
        );
        assert_eq!(out.source_seq, 7);
        assert_eq!(out.header.as_ref().unwrap().frame_id, "pelvis");
        assert_eq!(out.flags & ImuFlag::GyrSaturated as u32, 0);
        let sat = core.push(&raw([0, 0, 32767], [0, 0, 0])).remove(0);
        assert_ne!(sat.flags & ImuFlag::AccSaturated as u32, 0);
    }

    #[test]
    fn the_vertical_is_estimated_from_standing() {
        let mut core = CalibratorCore::new(None, Mounting::EstimateVertical, "");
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
            out.extend(core.push(&r));
        }
        assert_eq!(
            out.len(),
            1000,
            "held samples are all published once the vertical is known"
        );
        let last = out.last().unwrap().acc_mps2.unwrap();
        assert!(
            last.x.abs() < 1e-6 && last.y.abs() < 1e-6 && (last.z - 9.81).abs() < 0.01,
            "{last:?}"
        );
    }
}
