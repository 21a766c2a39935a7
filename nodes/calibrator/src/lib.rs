//! The calibrator node: `imu/raw` → `imu/calibrated` with the calibration file and the sensor →
//! body axis mapping; repeats the calibration in use on `calibration` every 5 s (for late
//! joiners). The method is `gait_calibration::core`'s.
use std::path::PathBuf;

use anyhow::Context;
use gait_calibration::core::{
    CalibratedSample, CalibrationFile, CalibratorCore, Mounting, RawSample, temperature_c,
};
use gait_model::formats::calibration::TriadCalibration as TriadFile;
use gait_model::{AxisMap, RestartGaps};
use gait_runtime::{Counters, NodeOperator, Outbox, Wiring};
use gait_schemas::Stamped;
use gait_schemas::foxglove::Vector3;
use gait_schemas::topics::{CALIBRATION, IMU_CALIBRATED, IMU_RAW};
use gait_schemas::v1::{
    Calibration, Header, ImuCalibrated, ImuFlag, ImuRaw, StatusLevel, TriadCalibration,
};

#[derive(clap::Args, Debug, Clone)]
pub struct CalibratorArgs {
    /// Calibration file written by `gait calibrate` (without it: conversion to SI only)
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Where each sensor axis points in the body (x forward, y left, z up), e.g. x=up,y=right,z=forward
    #[arg(long, conflicts_with = "estimate_vertical")]
    pub axes: Option<AxisMap>,
    /// Estimate the vertical from the first 2 s of standing (samples are held until then)
    #[arg(long)]
    pub estimate_vertical: bool,
}

fn triad(t: &TriadFile) -> TriadCalibration {
    TriadCalibration {
        matrix: t.matrix.concat(),
        bias: Some(vector(t.bias)),
        residual_rms: t.residual_rms,
    }
}

fn vector(v: [f64; 3]) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

/// What the core needs of a raw message.
fn raw_sample(m: &ImuRaw) -> RawSample {
    RawSample {
        acc: [m.acc_x, m.acc_y, m.acc_z],
        gyr: [m.gyr_x, m.gyr_y, m.gyr_z],
        mag: m.has_mag.then_some([m.mag_x, m.mag_y, m.mag_z]),
        acc_mps2_per_count: m.acc_mps2_per_count,
        gyr_radps_per_count: m.gyr_radps_per_count,
        mag_ut_per_count: m.mag_ut_per_count,
        odr_hz: f64::from(m.odr_hz),
    }
}

/// What the calibrated message keeps of its raw one.
struct Source {
    header: Option<Header>,
    flags: u32,
    temperature: Option<i32>,
}

pub struct CalibratorNode {
    core: CalibratorCore<Source>,
    calibration_id: String,
    /// The calibration in use, repeated every 5 s.
    message: Option<Calibration>,
    ticks: u64,
    reported_rotation: bool,
    calibrated: Vec<(CalibratedSample, Source)>,
    /// The device's samples no bridge read while one was down (a restarted bridge cannot know).
    bridge_restarts: RestartGaps,
}

impl NodeOperator for CalibratorNode {
    type Args = CalibratorArgs;
    type Input = ImuRaw;
    const NAME: &'static str = "calibrator";
    const ABOUT: &'static str = "gait/<device>/imu/raw -> gait/<device>/imu/calibrated (SI units, calibration file, axis mapping)";

    fn new(args: CalibratorArgs, _device: &str) -> anyhow::Result<Self> {
        let calibration: Option<CalibrationFile> = match &args.calibration {
            Some(path) => {
                let bytes = std::fs::read(path)
                    .with_context(|| format!("cannot read {}", path.display()))?;
                let file = CalibrationFile::from_slice(&bytes).with_context(|| {
                    format!("{} is not a gait-calibration/1 file", path.display())
                })?;
                anyhow::ensure!(
                    file.verdict == "ok",
                    "{}: the calibration was rejected ({})",
                    path.display(),
                    file.verdict
                );
                Some(file)
            }
            None => {
                tracing::warn!("no --calibration: publishing uncalibrated SI values");
                None
            }
        };
        let calibration_id = args
            .calibration
            .as_ref()
            .and_then(|p| p.file_stem())
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mounting = match (args.axes, args.estimate_vertical) {
            (Some(axes), _) => Mounting::Axes(axes),
            (None, true) => Mounting::EstimateVertical,
            (None, false) => Mounting::SensorAxes,
        };
        Ok(CalibratorNode {
            core: CalibratorCore::new(calibration.as_ref(), mounting),
            message: calibration.map(|c| Calibration {
                id: calibration_id.clone(),
                method: "Fong 2008 / Tedaldi 2014".into(),
                accelerometer: Some(triad(&c.accelerometer)),
                gyroscope: Some(triad(&c.gyroscope)),
                verdict: "ok".into(),
                ..Default::default()
            }),
            calibration_id,
            ticks: 0,
            reported_rotation: false,
            calibrated: Vec::new(),
            bridge_restarts: RestartGaps::default(),
        })
    }

    fn wiring(&self) -> Wiring<ImuRaw> {
        Wiring::new()
            .input(IMU_RAW, |m| m)
            .output(IMU_CALIBRATED)
            .output(CALIBRATION)
    }

    fn push(&mut self, m: ImuRaw, out: &mut Outbox) -> anyhow::Result<()> {
        let mut flags = m.flags;
        if let Some(stamp) = m.stamp_ns() {
            let seq = m.header.as_ref().map_or(0, |h| h.seq);
            let missing = self
                .bridge_restarts
                .observe(seq, stamp, f64::from(m.odr_hz));
            if missing > 0 {
                flags |= ImuFlag::GapBefore as u32;
                tracing::warn!(
                    "the serial bridge restarted: {missing} samples ({:.2} s) were not read",
                    missing as f64 / f64::from(m.odr_hz)
                );
            }
        }
        let source = Source {
            header: m.header.clone(),
            flags,
            temperature: m.has_temperature.then_some(m.temperature),
        };
        let mut calibrated = std::mem::take(&mut self.calibrated);
        self.core.push(raw_sample(&m), source, &mut calibrated);
        let frame = if self.core.in_body_axes() {
            "pelvis"
        } else {
            "imu"
        };
        for (c, source) in calibrated.drain(..) {
            let mut flags = source.flags;
            if c.acc_saturated {
                flags |= ImuFlag::AccSaturated as u32;
            }
            if c.gyr_saturated {
                flags |= ImuFlag::GyrSaturated as u32;
            }
            let header = source.header.as_ref();
            out.send(
                IMU_CALIBRATED,
                ImuCalibrated {
                    header: Some(Header {
                        stamp: header.and_then(|h| h.stamp),
                        seq: 0,
                        device_id: header.map(|h| h.device_id.clone()).unwrap_or_default(),
                        frame_id: frame.to_owned(),
                    }),
                    acc_mps2: Some(vector(c.acc_mps2)),
                    gyr_radps: Some(vector(c.gyr_radps)),
                    has_mag: c.mag_ut.is_some(),
                    mag_ut: c.mag_ut.map(vector),
                    has_temperature: source.temperature.is_some(),
                    temperature_c: temperature_c(source.temperature.unwrap_or(0)),
                    calibration_id: self.calibration_id.clone(),
                    source_seq: header.map_or(0, |h| h.seq),
                    flags,
                },
            )?;
        }
        self.calibrated = calibrated;
        if !self.reported_rotation
            && let Some(rot) = self.core.rotation()
        {
            self.reported_rotation = true;
            tracing::info!("vertical estimated from standing; sensor -> body rotation {rot:?}");
        }
        Ok(())
    }

    fn tick(&mut self, out: &mut Outbox) {
        if self.ticks.is_multiple_of(5)
            && let Some(m) = &self.message
        {
            // A declared output: sending cannot fail.
            let _ = out.send(CALIBRATION, m.clone());
        }
        self.ticks += 1;
    }

    fn report(&self, status: &Counters) {
        if self.reported_rotation {
            status.report(StatusLevel::Ok, "vertical estimated from standing");
        } else if self.message.is_none() {
            status.report(
                StatusLevel::Warn,
                "no calibration file: raw counts converted to SI only",
            );
        }
        status.set("held_dropped", self.core.dropped as f64);
        status.set(
            "samples_lost_at_bridge_restarts",
            self.bridge_restarts.missing as f64,
        );
    }
}
