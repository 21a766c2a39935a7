//! `gait-bench-analysis`: recording-hours analysed per second by `gait analyze`'s pipeline
//! (orientation → events → parameters, one core) and, in the same run on the same recordings,
//! by Mobilise-D's `MobilisedPipelineHealthy` (PyPI `mobgap`, numba-compiled; its first run,
//! which compiles, is excluded).
//!
//!     python3 -m pip install mobgap
//!     cargo run --release -p gait-bench --bin gait-bench-analysis -- [--python python3]
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use clap::Parser;
use gait_analysis::pipeline::{AnalysisConfig, analyze};
use gait_events::DetectorParams;
use gait_orientation::estimator::{Algorithm, EstimatorConfig};
use gait_parameters::EstimatorParams;

#[derive(Parser)]
struct Cli {
    /// Folder of the mobgap-lab recordings (the 2–4 min daily-activities trials are used)
    #[arg(long, default_value = "../shared/data/mobgap-lab")]
    data: PathBuf,
    /// Python with mobgap (empty: skip the peer)
    #[arg(long, default_value = "python3")]
    python: String,
    /// Repetitions of our pipeline over the recordings
    #[arg(long, default_value_t = 20)]
    repeat: usize,
}

const PEER: &str = r##"
import sys, time, warnings
warnings.filterwarnings("ignore")
import numpy as np, pandas as pd
from mobgap.data import GaitDatasetFromData
from mobgap.pipeline import MobilisedPipelineHealthy
files = sys.argv[1:]
data, meta, rec = {}, {}, {}
for i, f in enumerate(files):
    d = np.genfromtxt(f, delimiter=",", names=True)
    data[(str(i),)] = {"LowerBack": pd.DataFrame({
        "acc_x": d["acc_x_mps2"], "acc_y": d["acc_y_mps2"], "acc_z": d["acc_z_mps2"],
        "gyr_x": np.degrees(d["gyr_x_rads"]), "gyr_y": np.degrees(d["gyr_y_rads"]), "gyr_z": np.degrees(d["gyr_z_rads"])})}
    meta[(str(i),)] = {"height_m": 1.7, "sensor_height_m": 0.95, "cohort": "HA"}
    rec[(str(i),)] = {"measurement_condition": "laboratory"}
ds = GaitDatasetFromData(data, 100.0, meta, rec, index_cols=["trial"])
MobilisedPipelineHealthy().safe_run(ds[0])  # numba compilation
samples, t = 0, time.perf_counter()
for dp in ds:
    MobilisedPipelineHealthy().safe_run(dp)
    samples += len(dp.data_ss)
seconds = time.perf_counter() - t
print(f"{samples / 100.0 / 3600.0 / seconds:.4f}")
"##;

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&cli.data)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.to_string_lossy().contains("Test11") && p.to_string_lossy().ends_with(".imu.csv")
        })
        .collect();
    files.sort();
    anyhow::ensure!(
        !files.is_empty(),
        "no *Test11*.imu.csv in {}",
        cli.data.display()
    );
    let read = gait_io::ReadOptions {
        axes: Some("x=up,y=right,z=forward".parse()?),
        ..Default::default()
    };
    let inputs: Vec<_> = files
        .iter()
        .map(|f| gait_io::read_input(f, &read))
        .collect::<anyhow::Result<_>>()?;
    let hours: f64 = inputs
        .iter()
        .map(|i| i.samples.len() as f64 / 100.0 / 3600.0)
        .sum();
    let config = AnalysisConfig {
        orientation: EstimatorConfig::improved(Algorithm::BasicVqf),
        detector: DetectorParams::default(),
        parameters: EstimatorParams::default(),
    };
    let t = Instant::now();
    let mut steps = 0;
    for _ in 0..cli.repeat {
        for input in &inputs {
            steps += analyze(&config, &input.samples).steps.len();
        }
    }
    let ours = hours * cli.repeat as f64 / t.elapsed().as_secs_f64();
    println!(
        "{} recordings, {:.1} min in all; ours: {ours:.2} recording-hours/s ({:.0}x real time, one core; {} steps per pass)",
        files.len(),
        hours * 60.0,
        ours * 3600.0,
        steps / cli.repeat
    );
    if cli.python.is_empty() {
        return Ok(());
    }
    let out = Command::new(&cli.python)
        .arg("-c")
        .arg(PEER)
        .args(&files)
        .output()?;
    anyhow::ensure!(
        out.status.success(),
        "mobgap failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let peer: f64 = String::from_utf8_lossy(&out.stdout)
        .trim()
        .lines()
        .last()
        .unwrap_or("")
        .parse()?;
    println!(
        "mobgap MobilisedPipelineHealthy: {peer:.4} recording-hours/s ({:.0}x real time) -> ours {:.0}x faster",
        peer * 3600.0,
        ours / peer
    );
    Ok(())
}
