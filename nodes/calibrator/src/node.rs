//! The calibrator node: `gait/<device>/imu/raw` → `gait/<device>/imu/calibrated`, with the
//! calibration file and the sensor → body axis mapping; publishes the calibration in use on
//! `gait/<device>/calibration` (every 5 s, for late joiners).
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use gait_import::AxisMap;
use gait_runtime::{BusArgs, Node, keys};
use gait_schemas::foxglove::Vector3;
use gait_schemas::v1::{Calibration, ImuCalibrated, ImuRaw, StatusLevel, TriadCalibration};

use crate::core::{CalibrationFile, CalibratorCore, Mounting, TriadFile};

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
    #[arg(long, env = "GAIT_DEVICE", default_value = "lb01")]
    pub device: String,
    #[arg(long, env = "GAIT_NODE_NAME", default_value = "calibrator")]
    pub name: String,
    #[command(flatten)]
    pub bus: BusArgs,
}

fn triad(t: &TriadFile) -> TriadCalibration {
    TriadCalibration {
        matrix: t.matrix.concat(),
        bias: Some(Vector3 {
            x: t.bias[0],
            y: t.bias[1],
            z: t.bias[2],
        }),
        residual_rms: 0.0,
    }
}

pub async fn run(args: CalibratorArgs) -> anyhow::Result<()> {
    let calibration: Option<CalibrationFile> = match &args.calibration {
        Some(path) => Some(
            serde_json::from_slice(
                &std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?,
            )
            .with_context(|| format!("{} is not a gait-calibration/1 file", path.display()))?,
        ),
        None => None,
    };
    let id = args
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
    let mut core = CalibratorCore::new(calibration.as_ref(), mounting, &id);
    let node = Node::open(&args.name, &args.device, &args.bus).await?;
    let mut inbox = node
        .inbox::<ImuRaw>(&keys::stream(&args.device, keys::IMU_RAW))
        .await?;
    let mut out = node
        .publisher::<ImuCalibrated>(keys::IMU_CALIBRATED)
        .await?;
    let mut calibration_pub = node.publisher::<Calibration>("calibration").await?;
    let _status = node.start_status().await?;
    if calibration.is_none() {
        node.counters.report(
            StatusLevel::Warn,
            "no calibration file: raw counts converted to SI only",
        );
        tracing::warn!("no --calibration: publishing uncalibrated SI values");
    }
    let message = calibration.map(|c| Calibration {
        id: id.clone(),
        method: "Fong 2008 / Tedaldi 2014".into(),
        accelerometer: Some(triad(&c.accelerometer)),
        gyroscope: Some(triad(&c.gyroscope)),
        verdict: "ok".into(),
        ..Default::default()
    });
    let mut tick = tokio::time::interval(Duration::from_secs(5));
    let shutdown = gait_runtime::shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = tick.tick() => {
                if let Some(m) = &message {
                    calibration_pub.put(&mut m.clone()).await?;
                }
            }
            received = inbox.recv() => {
                let Some(r) = received else { break };
                let had_rotation = core.rotation().is_some();
                for mut calibrated in core.push(&r.message) {
                    out.put(&mut calibrated).await?;
                }
                if !had_rotation && let Some(rot) = core.rotation() {
                    tracing::info!("vertical estimated from standing; sensor -> body rotation {rot:?}");
                    node.counters.report(StatusLevel::Ok, "vertical estimated from standing");
                }
                node.counters.set("held_dropped", core.dropped as f64);
            }
        }
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = node.close().await;
    Ok(())
}
