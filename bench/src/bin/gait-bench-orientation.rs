//! `gait-bench-orientation`: samples per second of the orientation core (every algorithm, 6D and
//! 9D, as published and improved) and of the peers on the same data in the same run: the
//! authors' VQF and BasicVQF (PyPI `vqf`, C++ batch API), Fusion (PyPI `imufusion`, C, one
//! Python call per sample: it has no batch API) and Madgwick of the Python `ahrs` package.
//!
//!     python3 -m pip install vqf imufusion ahrs numpy
//!     cargo run --release -p gait-bench --bin gait-bench-orientation -- [--samples 2000000] [--python python3]
use std::io::Write;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use clap::Parser;
use gait_orientation::estimator::{Algorithm, EstimatorConfig, ImuSample, OrientationEstimator};
use gait_orientation::quat::Vec3;

#[derive(Parser)]
struct Cli {
    /// Samples in the benchmark record (the source trial is repeated to this length)
    #[arg(long, default_value_t = 2_000_000)]
    samples: usize,
    /// Source of real motion (IMU CSV with magnetometer); a synthetic record when absent
    #[arg(
        long,
        default_value = "../shared/data/broad-subset/21_undisturbed_fast_combined.imu.csv"
    )]
    source: PathBuf,
    /// Python with vqf, imufusion, ahrs and numpy (empty: skip the peers)
    #[arg(long, default_value = "python3")]
    python: String,
}

const PEERS: &str = r##"
import sys, time, numpy as np
path, n, fs = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
d = np.fromfile(path, dtype='<f8').reshape(n, 9)
acc, gyr, mag = [np.ascontiguousarray(d[:, i:i + 3]) for i in (0, 3, 6)]
def report(name, seconds, count):
    print(f"{name}\t{count / seconds:.0f}", flush=True)
try:
    from vqf import VQF, BasicVQF
    for name, make, with_mag in [("vqf VQF 6D (C++ batch)", lambda: VQF(1 / fs), False),
                                 ("vqf VQF 9D (C++ batch)", lambda: VQF(1 / fs), True),
                                 ("vqf BasicVQF 6D (C++ batch)", lambda: BasicVQF(1 / fs), False),
                                 ("vqf BasicVQF 9D (C++ batch)", lambda: BasicVQF(1 / fs), True)]:
        f = make(); t = time.perf_counter()
        f.updateBatch(gyr, acc, mag if with_mag else None)
        report(name, time.perf_counter() - t, n)
except ImportError as e:
    print(f"# vqf missing: {e}")
try:
    import imufusion
    m = min(n, 500_000)
    ahrs = imufusion.Ahrs()
    if hasattr(ahrs, "set_sample_period"):
        ahrs.set_sample_period(1 / fs)
    g_deg = np.degrees(gyr[:m]); a_g = acc[:m] / 9.80665
    t = time.perf_counter()
    for i in range(m):
        ahrs.update_no_magnetometer(g_deg[i], a_g[i])
    report("imufusion Ahrs 6D (per-sample calls)", time.perf_counter() - t, m)
except ImportError as e:
    print(f"# imufusion missing: {e}")
try:
    from ahrs.filters import Madgwick
    m = min(n, 100_000)
    f = Madgwick(frequency=fs); q = np.array([1.0, 0, 0, 0]); t = time.perf_counter()
    for i in range(m):
        q = f.updateIMU(q, gyr=gyr[i], acc=acc[i])
    report("ahrs Madgwick 6D (Python)", time.perf_counter() - t, m)
except ImportError as e:
    print(f"# ahrs missing: {e}")
"##;

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let (base, fs) = match gait_io::read_input(&cli.source, &Default::default()) {
        Ok(input) if input.has_mag => {
            let fs = (input.samples.len() - 1) as f64
                / (input.samples[input.samples.len() - 1].t_s - input.samples[0].t_s);
            (input.samples, fs)
        }
        _ => {
            eprintln!("{} unavailable: synthetic motion", cli.source.display());
            let fs = 238.0;
            let samples = (0..60_000)
                .map(|i| {
                    let t = i as f64 / fs;
                    ImuSample {
                        t_s: t,
                        acc: Vec3::new((t * 2.0).sin(), (t * 1.3).cos(), 9.81),
                        gyr: Vec3::new((t * 3.0).sin(), (t * 0.7).cos(), 0.5 * (t * 1.9).sin()),
                        mag: Some(Vec3::new(20.0 * t.cos(), 20.0 * t.sin(), -40.0)),
                    }
                })
                .collect();
            (samples, fs)
        }
    };
    let samples: Vec<ImuSample> = (0..cli.samples)
        .map(|i| {
            let s = base[i % base.len()];
            ImuSample {
                t_s: i as f64 / fs,
                ..s
            }
        })
        .collect();
    println!(
        "{} samples at {fs:.1} Hz (from {})",
        samples.len(),
        cli.source.display()
    );

    let mut ours = Vec::new();
    for algorithm in [Algorithm::Madgwick, Algorithm::Mahony, Algorithm::BasicVqf] {
        for (variant, base) in [
            ("published", EstimatorConfig::published(algorithm)),
            ("improved", EstimatorConfig::improved(algorithm)),
        ] {
            for use_mag in [false, true] {
                let config = EstimatorConfig {
                    use_mag,
                    rate_hz: Some(fs),
                    ..base.clone()
                };
                let mut core = OrientationEstimator::new(config);
                let t = Instant::now();
                let mut n = 0usize;
                let mut check = 0.0;
                let mut out = Vec::with_capacity(64);
                for s in &samples {
                    out.clear();
                    core.push_into(*s, &mut out);
                    for e in &out {
                        n += 1;
                        check += e.q.w;
                    }
                }
                let rate = n as f64 / t.elapsed().as_secs_f64();
                let name = format!(
                    "{} {} {}",
                    algorithm.name(),
                    if use_mag { "9D" } else { "6D" },
                    variant
                );
                println!(
                    "ours  {name:<28} {:>12.0} samples/s  (checksum {check:.3})",
                    rate
                );
                ours.push((name, rate));
            }
        }
    }
    if cli.python.is_empty() {
        return Ok(());
    }
    let dir = tempfile::tempdir()?;
    let data = dir.path().join("imu.f64");
    let mut file = std::io::BufWriter::new(std::fs::File::create(&data)?);
    for s in &samples {
        let m = s.mag.unwrap_or_default();
        for v in [
            s.acc.x, s.acc.y, s.acc.z, s.gyr.x, s.gyr.y, s.gyr.z, m.x, m.y, m.z,
        ] {
            file.write_all(&v.to_le_bytes())?;
        }
    }
    file.flush()?;
    drop(file);
    let output = Command::new(&cli.python)
        .args([
            "-c",
            PEERS,
            &data.to_string_lossy(),
            &samples.len().to_string(),
            &fs.to_string(),
        ])
        .output()?;
    anyhow::ensure!(
        output.status.success(),
        "peers failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let find = |name: &str| {
        ours.iter()
            .find(|(n, _)| n == name)
            .map(|(_, r)| *r)
            .unwrap_or(f64::NAN)
    };
    for line in String::from_utf8_lossy(&output.stdout).lines() {
        let Some((name, rate)) = line.split_once('\t') else {
            println!("{line}");
            continue;
        };
        let rate: f64 = rate.parse()?;
        // Like for like: BasicVQF against our published BasicVQF, VQF (rest and motion bias
        // estimation) and Fusion against ours with rest-bias estimation, ahrs against Madgwick.
        let dims = if name.contains("9D") { "9D" } else { "6D" };
        let ours_name = if name.contains("BasicVQF") {
            format!("basic-vqf {dims} published")
        } else if name.contains("VQF") || name.contains("imufusion") {
            format!("basic-vqf {dims} improved")
        } else {
            "madgwick 6D published".to_owned()
        };
        let ratio = find(&ours_name) / rate;
        println!("peer  {name:<36} {rate:>12.0} samples/s  -> ours ({ours_name}) {ratio:.2}x");
    }
    Ok(())
}
