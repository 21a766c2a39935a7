//! `gait-bench-hour`: the time `gait analyze` takes per recording-hour, end to end (MCAP in,
//! JSON out, the release executable), against Mobilise-D's `MobilisedPipelineHealthy` on the
//! same hour in the same run, and against its own parts (reading the recording, reading and
//! the orientation filter) in process; then the folder mode on 1 and 2 cores.
//!
//! The hour: mobgap-lab's walks (straight and daily activities) looped with 5–40 s of standing
//! between them until ~74 % of it is walking, 100 Hz, written as an IMU CSV and imported with
//! `gait import`.
//!
//!     cargo build --release -p gait -p gait-bench
//!     target/release/gait-bench-hour [--python python3] [--repeat 5]
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Parser;
use gait_analysis::pipeline::{AnalysisConfig, Pipeline};
use gait_events::DetectorParams;
use gait_orientation::estimator::{Algorithm, EstimatorConfig, OrientationEstimator};
use gait_parameters::EstimatorParams;

#[derive(Parser)]
struct Cli {
    /// Folder of the mobgap-lab recordings the hour is made of
    #[arg(long, default_value = "../shared/data/mobgap-lab")]
    data: PathBuf,
    /// Python with mobgap (empty: no peer)
    #[arg(long, default_value = "python3")]
    python: String,
    /// Runs of each measurement (the median is reported)
    #[arg(long, default_value_t = 5)]
    repeat: usize,
    /// Recordings in the folder-mode run
    #[arg(long, default_value_t = 8)]
    cohort: usize,
    /// Keep the generated files in this folder (default: a temporary one)
    #[arg(long)]
    keep: Option<PathBuf>,
}

const FS: f64 = 100.0;
const HOUR: usize = 360_000;

/// The hour as CSV rows (t, acc, gyr): the trials looped, standing between them.
fn make_hour(data: &Path, out: &Path) -> anyhow::Result<f64> {
    let mut trials: Vec<PathBuf> = std::fs::read_dir(data)
        .with_context(|| format!("cannot read {}", data.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".imu.csv"))
        .collect();
    trials.sort();
    if trials.is_empty() {
        bail!("no *.imu.csv in {}", data.display());
    }
    let rows: Vec<Vec<[f64; 6]>> = trials
        .iter()
        .map(|f| {
            let reader = gait_io::CsvReader::new(std::fs::File::open(f)?)?;
            reader
                .map(|s| {
                    let s = s?;
                    let (a, g) = (s.acc_mps2, s.gyr_radps);
                    Ok([a[0], a[1], a[2], g[0], g[1], g[2]])
                })
                .collect::<anyhow::Result<Vec<_>>>()
        })
        .collect::<anyhow::Result<_>>()?;
    let mut w = std::io::BufWriter::new(std::fs::File::create(out)?);
    writeln!(
        w,
        "t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads"
    )?;
    let (mut n, mut walking, mut k) = (0usize, 0usize, 0usize);
    // A fixed pseudo-random sequence: the same hour every run.
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    while n < HOUR {
        for r in &rows[k % rows.len()] {
            if n == HOUR {
                break;
            }
            writeln!(
                w,
                "{:.2},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
                n as f64 / FS,
                r[0],
                r[1],
                r[2],
                r[3],
                r[4],
                r[5]
            )?;
            n += 1;
            walking += 1;
        }
        k += 1;
        if walking as f64 / n as f64 > 0.74 {
            let still = (5.0 + 35.0 * next()) * FS;
            for _ in 0..still as usize {
                if n == HOUR {
                    break;
                }
                let noise = |s: f64, next: &mut dyn FnMut() -> f64| s * (next() - 0.5);
                writeln!(
                    w,
                    "{:.2},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
                    n as f64 / FS,
                    9.81 + noise(0.04, &mut next),
                    noise(0.04, &mut next),
                    noise(0.04, &mut next),
                    noise(0.004, &mut next),
                    noise(0.004, &mut next),
                    noise(0.004, &mut next)
                )?;
                n += 1;
            }
        }
    }
    w.flush()?;
    Ok(walking as f64 / n as f64)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median seconds of `f` over `repeat` runs, after one run not counted.
fn time(repeat: usize, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<f64> {
    // One run first, not counted (hyperfine's warm-up): the file in the page cache, as the
    // peer's data is in memory before its runs; a first read from disk is a disk's figure.
    f()?;
    let mut runs = Vec::new();
    for _ in 0..repeat {
        let t = Instant::now();
        f()?;
        runs.push(t.elapsed().as_secs_f64());
    }
    Ok(median(runs))
}

fn gait() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.join("gait")))
        .unwrap_or_else(|| PathBuf::from("gait"))
}

fn run(command: &mut Command) -> anyhow::Result<()> {
    let out = command.output()?;
    if !out.status.success() {
        bail!(
            "{command:?} failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(())
}

const PEER: &str = r##"
import sys, time, warnings
warnings.filterwarnings("ignore")
import numpy as np, pandas as pd
from mobgap.data import GaitDatasetFromData
from mobgap.pipeline import MobilisedPipelineHealthy
d = np.genfromtxt(sys.argv[1], delimiter=",", names=True)
df = pd.DataFrame({"acc_x": d["acc_x_mps2"], "acc_y": d["acc_y_mps2"], "acc_z": d["acc_z_mps2"],
    "gyr_x": np.degrees(d["gyr_x_rads"]), "gyr_y": np.degrees(d["gyr_y_rads"]), "gyr_z": np.degrees(d["gyr_z_rads"])})
ds = GaitDatasetFromData({("hour",): {"LowerBack": df}}, 100.0,
    {("hour",): {"height_m": 1.7, "sensor_height_m": 0.95, "cohort": "HA"}},
    {("hour",): {"measurement_condition": "free_living"}}, index_cols=["trial"])
small = GaitDatasetFromData({("warm",): {"LowerBack": df.iloc[:6000]}}, 100.0,
    {("warm",): {"height_m": 1.7, "sensor_height_m": 0.95, "cohort": "HA"}},
    {("warm",): {"measurement_condition": "free_living"}}, index_cols=["trial"])
MobilisedPipelineHealthy().safe_run(small[0])  # numba compilation, not counted
runs = []
for _ in range(int(sys.argv[2])):
    t = time.perf_counter()
    MobilisedPipelineHealthy().safe_run(ds[0])
    runs.append(time.perf_counter() - t)
runs.sort()
print(f"{runs[len(runs) // 2]:.4f}")
"##;

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let tmp = tempfile::tempdir()?;
    let dir = cli.keep.clone().unwrap_or_else(|| tmp.path().to_owned());
    std::fs::create_dir_all(&dir)?;
    let csv = dir.join("hour.imu.csv");
    let mcap = dir.join("hour.mcap");
    let walking = make_hour(&cli.data, &csv)?;
    let _ = std::fs::remove_file(&mcap);
    run(Command::new(gait())
        .args(["import", &csv.to_string_lossy(), "-o"])
        .arg(&mcap)
        .args(["--axes", "x=up,y=right,z=forward"]))?;
    println!(
        "one synthetic hour at {FS} Hz, {:.0} % walking, {:.1} MB recording (zstd chunks)",
        100.0 * walking,
        std::fs::metadata(&mcap)?.len() as f64 / 1e6
    );
    let json = dir.join("hour.json");
    let end_to_end = time(cli.repeat, || {
        run(Command::new(gait())
            .args(["analyze", &mcap.to_string_lossy(), "--leg-length", "0.95"])
            .arg("--json")
            .arg(&json))
    })?;
    let config = AnalysisConfig {
        orientation: EstimatorConfig::improved(Algorithm::BasicVqf),
        detector: DetectorParams::default(),
        parameters: EstimatorParams {
            leg_length_m: 0.95,
            ..EstimatorParams::default()
        },
    };
    let read_only = time(cli.repeat, || {
        let mut n = 0u64;
        gait_io::stream_input(&mcap, &Default::default(), |_| n += 1)?;
        Ok(())
    })?;
    let orientation = time(cli.repeat, || {
        let mut core = OrientationEstimator::new(config.orientation.clone());
        let mut out = Vec::new();
        gait_io::stream_input(&mcap, &Default::default(), |s| {
            out.clear();
            core.push_into(s.imu, &mut out);
        })?;
        Ok(())
    })?;
    let pipeline = time(cli.repeat, || {
        let mut p = Pipeline::new(&config);
        gait_io::stream_input(&mcap, &Default::default(), |s| p.push_input(s))?;
        p.finish();
        Ok(())
    })?;
    println!(
        "{:<52} {:>8} {:>12}",
        "per recording-hour", "seconds", "ratio"
    );
    let row = |name: &str, s: f64, reference: f64, what: &str| {
        println!("{name:<52} {s:>8.3} {:>8.2}x {what}", s / reference);
    };
    row(
        "read the recording (decompress, decode, order)",
        read_only,
        orientation,
        "of read + orientation",
    );
    row(
        "read + orientation filter (in process)",
        orientation,
        orientation,
        "",
    );
    row(
        "read + the whole pipeline (in process)",
        pipeline,
        orientation,
        "of read + orientation",
    );
    row(
        "gait analyze FILE --json OUT (end to end)",
        end_to_end,
        orientation,
        "of read + orientation",
    );
    // The folder mode: the hour `cohort` times (hard links), on 1 and 2 cores.
    let folder = dir.join("cohort");
    let _ = std::fs::remove_dir_all(&folder);
    std::fs::create_dir_all(&folder)?;
    for i in 0..cli.cohort {
        let link = folder.join(format!("s{i:02}.mcap"));
        std::fs::hard_link(&mcap, &link).or_else(|_| std::fs::copy(&mcap, &link).map(|_| ()))?;
    }
    let results = dir.join("cohort-out");
    let mut per_core = Vec::new();
    for jobs in [1, 2] {
        let s = time(cli.repeat.min(3), || {
            let _ = std::fs::remove_dir_all(&results);
            run(Command::new(gait())
                .args(["analyze", &folder.to_string_lossy(), "--leg-length", "0.95"])
                .arg("--out")
                .arg(&results)
                .args(["--jobs", &jobs.to_string()]))
        })?;
        let rate = cli.cohort as f64 / s;
        per_core.push(rate);
        println!(
            "{:<52} {:>8.3} {rate:>8.1} recording-hours/s",
            format!(
                "gait analyze FOLDER --out DIR --jobs {jobs} ({} h)",
                cli.cohort
            ),
            s
        );
    }
    println!(
        "{:<52} {:>17.2}x",
        "folder mode, 2 cores against 1",
        per_core[1] / per_core[0]
    );
    if !cli.python.is_empty() {
        let out = Command::new(&cli.python)
            .arg("-c")
            .arg(PEER)
            .arg(&csv)
            .arg(cli.repeat.min(3).to_string())
            .output()?;
        if !out.status.success() {
            bail!("mobgap failed: {}", String::from_utf8_lossy(&out.stderr));
        }
        let peer: f64 = String::from_utf8_lossy(&out.stdout)
            .trim()
            .lines()
            .last()
            .unwrap_or("")
            .parse()?;
        println!(
            "{:<52} {peer:>8.3} -> gait analyze is {:.0}x faster",
            "Mobilise-D MobilisedPipelineHealthy (same hour)",
            peer / end_to_end
        );
    }
    Ok(())
}
