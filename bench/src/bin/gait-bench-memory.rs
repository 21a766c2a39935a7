//! `gait-bench-memory`: every node's resident memory over a long recording replayed through the
//! analysis graph as fast as it goes (replay → orientation filter → event detector → parameter
//! estimator, and the recorder of everything), sampled from /proc: flat, or growing with the
//! hours? And what was lost on the way: the gaps in every recorded stream's sequence numbers and
//! the input gaps and drops every node's last status counts.
//!
//!     cargo build --release --workspace --bins
//!     target/release/gait-bench-memory RECORDING.mcap [--every 5]
//!
//! A long recording: `gait-bench-hour --keep DIR` makes an hour; `gait import` of that CSV
//! repeated (t_s running on) makes a day.
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use gait_bench::{graph, read_recording};

#[derive(Parser)]
struct Cli {
    /// The recording to replay (gait.v1.ImuCalibrated)
    recording: PathBuf,
    /// Seconds between two samples of the processes' memory
    #[arg(long, default_value_t = 5.0)]
    every: f64,
    /// Folder of the executables (default: this one's)
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let gait = gait_bench::gait_executable(cli.bin_dir.as_deref())?;
    let recording = std::fs::canonicalize(&cli.recording)
        .with_context(|| format!("cannot open {}", cli.recording.display()))?;
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("out");
    let port = gait_bench::free_port()?;
    let launch = dir.path().join("launch.yaml");
    std::fs::write(
        &launch,
        format!(
            "name: memory\nrouter:\n  listen: [tcp/127.0.0.1:{port}]\nnodes:\n  - {{ id: recorder, bin: gait-recorder, params: {{ output: '{}' }} }}\n  - {{ id: parameter-estimator, bin: gait-parameter-estimator }}\n  - {{ id: event-detector, bin: gait-event-detector }}\n  - {{ id: orientation-filter, bin: gait-orientation-filter }}\n  - {{ id: replay, bin: gait-replay, args: ['{}'], params: {{ rate: 0 }}, on_exit: shutdown }}\n",
            out.display(),
            recording.display()
        ),
    )?;
    std::fs::create_dir_all(&out)?;
    let log = std::fs::File::create(dir.path().join("launch.log"))?;
    let started = Instant::now();
    let mut child = Command::new(&gait)
        .arg("launch")
        .arg(&launch)
        .stdout(Stdio::null())
        .stderr(Stdio::from(log))
        .spawn()
        .context("gait launch")?;
    // role -> (seconds since start, RSS bytes)
    let mut series: BTreeMap<String, Vec<(f64, u64)>> = BTreeMap::new();
    while child.try_wait()?.is_none() {
        let t = started.elapsed().as_secs_f64();
        for (role, _, rss) in graph(child.id()) {
            series.entry(role).or_default().push((t, rss));
        }
        std::thread::sleep(Duration::from_secs_f64(cli.every));
    }
    let status = child.wait()?;
    let total = started.elapsed().as_secs_f64();
    println!(
        "{}: replayed through the analysis graph in {total:.0} s (launch exit {}); resident memory, MB:",
        recording.display(),
        status.code().map_or("signal".into(), |c| c.to_string())
    );
    println!(
        "{:<22} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "node", "at 10 %", "at 50 %", "at 90 %", "max", "samples"
    );
    for (role, s) in &series {
        // The run's own span of this process (the replay and the nodes start at different times).
        let at = |q: f64| {
            let t = q * total;
            s.iter()
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
                .map_or(0.0, |x| x.1 as f64 / 1e6)
        };
        let max = s.iter().map(|x| x.1).max().unwrap_or(0) as f64 / 1e6;
        println!(
            "{role:<22} {:>8.1} {:>8.1} {:>8.1} {max:>8.1} {:>8}",
            at(0.1),
            at(0.5),
            at(0.9),
            s.len()
        );
    }
    let rec = read_recording(&out)?;
    let count = |stream: &str| rec.per_stream.get(stream).copied().unwrap_or(0);
    println!(
        "recorded: {} IMU samples, {} orientations, {} events, {} steps, {} bouts; loss: {} recorded-sequence gaps in {} messages; nodes' input gaps {} and drops {} ({} nodes' last status)",
        count("imu/calibrated"),
        count("orientation"),
        count("events"),
        count("steps"),
        count("bouts"),
        rec.gaps,
        rec.messages,
        rec.node_gaps,
        rec.node_dropped,
        rec.nodes_reporting
    );
    Ok(())
}
