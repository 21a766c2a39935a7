//! `gait-bench-allan`: the overlapping Allan deviation of 24 h of 238 Hz data (20.6 M samples)
//! by `gait noise`'s core, and by allantools' `oadev` (the Python reference) on the same data in
//! the same run.
//!
//!     python3 -m pip install allantools numpy
//!     cargo run --release -p gait-bench --bin gait-bench-allan -- [--hours 24] [--python python3]
use std::io::Write;
use std::time::Instant;

use clap::Parser;
use gait_calibration::allan::{self, TauSet};

#[derive(Parser)]
struct Cli {
    #[arg(long, default_value_t = 24.0)]
    hours: f64,
    #[arg(long, default_value_t = 238.0)]
    fs: f64,
    /// Python with allantools and numpy
    #[arg(long, default_value = "python3")]
    python: String,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let n = (cli.hours * 3600.0 * cli.fs) as usize;
    // White noise plus a random walk, from a fast deterministic generator.
    let mut s = 0x243F6A8885A308D3u64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut walk = 0.0;
    let data: Vec<f64> = (0..n)
        .map(|_| {
            walk += 1e-6 * next();
            0.01 * next() + walk
        })
        .collect();
    println!("{n} samples ({} h at {} Hz)", cli.hours, cli.fs);

    for set in [TauSet::Octave, TauSet::Decade] {
        let t = Instant::now();
        let curve = allan::oadev(&data, cli.fs, set);
        println!(
            "gait noise core, one axis, {set:?}: {} taus in {:.2} s",
            curve.len(),
            t.elapsed().as_secs_f64()
        );
    }
    let t = Instant::now();
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..6)
            .map(|_| scope.spawn(|| allan::oadev(&data, cli.fs, TauSet::Decade)))
            .collect();
        for h in handles {
            let _ = h.join();
        }
    });
    let six_axes = t.elapsed().as_secs_f64();
    println!("gait noise core, six axes (threads), Decade: {six_axes:.2} s");

    let t = Instant::now();
    let ours = allan::oadev(&data, cli.fs, TauSet::Octave);
    let ours_s = t.elapsed().as_secs_f64();
    let dir = tempfile::tempdir()?;
    let raw = dir.path().join("rate.f64");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&raw)?);
    for v in &data {
        f.write_all(&v.to_le_bytes())?;
    }
    f.flush()?;
    drop(f);
    let script = r#"
import sys, time, numpy as np, allantools
y = np.fromfile(sys.argv[1], dtype='<f8')
t = time.perf_counter()
taus, dev, err, n = allantools.oadev(y, rate=float(sys.argv[2]), data_type="freq", taus="octave")
el = time.perf_counter() - t
print(el)
for a, b in zip(taus, dev):
    print(a, b)
"#;
    match std::process::Command::new(&cli.python)
        .args(["-c", script])
        .arg(&raw)
        .arg(cli.fs.to_string())
        .output()
    {
        Ok(out) if out.status.success() => {
            let text = String::from_utf8_lossy(&out.stdout);
            let mut lines = text.lines();
            let peer_s: f64 = lines
                .next()
                .and_then(|l| l.trim().parse().ok())
                .unwrap_or(f64::NAN);
            let mut worst = 0f64;
            let mut compared = 0;
            for line in lines {
                let v: Vec<f64> = line
                    .split_whitespace()
                    .filter_map(|x| x.parse().ok())
                    .collect();
                if let [tau, dev] = v[..]
                    && let Some(p) = ours
                        .iter()
                        .find(|p| (p.tau_s - tau).abs() < 1e-9 * tau.max(1.0))
                {
                    worst = worst.max(((p.deviation - dev) / dev).abs());
                    compared += 1;
                }
            }
            println!(
                "allantools oadev, one axis, octave: {peer_s:.2} s; ours {ours_s:.2} s -> allantools/ours = {:.1}x; {compared} taus agree to {worst:.1e} relative",
                peer_s / ours_s
            );
        }
        Ok(out) => println!("peer failed: {}", String::from_utf8_lossy(&out.stderr)),
        Err(e) => println!("peer not available ({e}): pip install allantools numpy"),
    }
    Ok(())
}
