//! `gait-bench-units`: N simulated sensor units at 238 Hz, each through the full graph — its own
//! serial bridge (over a pseudo-terminal), calibrator, orientation filter, event detector and
//! parameter estimator — and one recorder of everything, under one `gait launch` (its embedded
//! router carries it all). For each N it prints what was lost and where, the CPU of the whole
//! graph per device (steady state, from /proc) and by node role, and the graph's memory.
//!
//! Loss is counted twice: by every node (its status's `sequence_gaps`, the messages missing in
//! the per-topic sequence numbers of its inputs; the last status each node published, as
//! recorded) and in the recording (gaps in the sequence numbers of every recorded stream).
//!
//!     cargo build --release --workspace --bins
//!     target/release/gait-bench-units [--units 1,8,16,32,64] [--seconds 60]
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::Parser;
use gait_bench::{graph, read_recording};

#[derive(Parser)]
struct Cli {
    /// Numbers of units to run, one graph after the other
    #[arg(long, value_delimiter = ',', default_values_t = [1, 8, 16, 32, 64])]
    units: Vec<usize>,
    /// Seconds each simulated unit streams
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Folder of the executables (default: this one's)
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Keep each run's files in this folder
    #[arg(long)]
    keep: Option<PathBuf>,
}

const ROLES: [&str; 6] = [
    "serial-bridge",
    "calibrator",
    "orientation-filter",
    "event-detector",
    "parameter-estimator",
    "sim",
];

fn launch_file(dir: &Path, units: usize, seconds: f64, port: u16) -> String {
    let mut y = format!(
        "name: units-{units}\nrouter:\n  listen: [tcp/127.0.0.1:{port}]\nnodes:\n  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n",
        dir.join("out").display()
    );
    let unit = |i: usize| format!("u{i:03}");
    for i in 0..units {
        let u = unit(i);
        let tty = dir.join(format!("tty-{u}"));
        y += &format!(
            "  - {{ id: serial-bridge-{u}, bin: gait-serial-bridge, device: {u}, params: {{ port: '{}', max-retry-s: 0.2 }}, outputs: [imu/raw, device] }}\n",
            tty.display()
        );
        y += &format!(
            "  - {{ id: calibrator-{u}, bin: gait-calibrator, device: {u}, params: {{ axes: 'x=forward,y=left,z=up' }} }}\n"
        );
        for role in [
            "orientation-filter",
            "event-detector",
            "parameter-estimator",
        ] {
            y += &format!("  - {{ id: {role}-{u}, bin: gait-{role}, device: {u} }}\n");
        }
    }
    for i in 0..units {
        let u = unit(i);
        let tty = dir.join(format!("tty-{u}"));
        // The last unit to start ends the launch when its walk is over.
        let on_exit = if i + 1 == units { "shutdown" } else { "ignore" };
        y += &format!(
            "  - {{ id: sim-{u}, bin: gait, args: [sim], device: {u}, params: {{ pty: '{}', source: walk, duration: {seconds}, seed: {i} }}, outputs: [], wait_ready: false, on_exit: {on_exit} }}\n",
            tty.display()
        );
    }
    y
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let gait = gait_bench::gait_executable(cli.bin_dir.as_deref())?;
    println!(
        "{} simulated units at 238 Hz, {} s each, full graph per unit (bridge, calibrator, orientation, events, parameters) + one recorder; {} cores",
        cli.units
            .iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join("/"),
        cli.seconds,
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    for &n in &cli.units {
        let tmp = tempfile::tempdir()?;
        let dir = match &cli.keep {
            Some(k) => {
                let d = k.join(format!("units-{n}"));
                std::fs::create_dir_all(&d)?;
                d
            }
            None => tmp.path().to_owned(),
        };
        std::fs::create_dir_all(dir.join("out"))?;
        let launch = dir.join("launch.yaml");
        std::fs::write(
            &launch,
            launch_file(&dir, n, cli.seconds, gait_bench::free_port()?),
        )?;
        let log = std::fs::File::create(dir.join("launch.log"))?;
        let started = Instant::now();
        let mut child = Command::new(&gait)
            .arg("launch")
            .arg(&launch)
            .stdout(Stdio::from(log.try_clone()?))
            .stderr(Stdio::from(log))
            .spawn()
            .context("gait launch")?;
        let pid = child.id();
        // Steady state: from 5 s after the last unit's pseudo-terminal appears to 5 s before
        // its walk ends.
        let last_tty = dir.join(format!("tty-u{:03}", n - 1));
        while !last_tty.exists() {
            if child.try_wait()?.is_some() {
                bail!(
                    "the launch ended early: see {}",
                    dir.join("launch.log").display()
                );
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let setup_s = started.elapsed().as_secs_f64();
        let window = (cli.seconds - 10.0).max(1.0);
        std::thread::sleep(Duration::from_secs_f64(5.0));
        let t_a = Instant::now();
        let a = graph(pid);
        std::thread::sleep(Duration::from_secs_f64(window));
        let b = graph(pid);
        let elapsed = t_a.elapsed().as_secs_f64();
        let status = child.wait()?;
        let total_s = started.elapsed().as_secs_f64();
        let cpu = |g: &[(String, f64, u64)], role: &str| -> f64 {
            g.iter()
                .filter(|(r, _, _)| role.is_empty() || r == role)
                .map(|(_, c, _)| c)
                .sum()
        };
        let share = |role: &str| 100.0 * (cpu(&b, role) - cpu(&a, role)) / elapsed;
        let rss: u64 = b.iter().map(|(_, _, r)| r).sum();
        let rec = read_recording(&dir.join("out"))?;
        let raw = rec.per_stream.get("imu/raw").copied().unwrap_or(0);
        let calibrated = rec.per_stream.get("imu/calibrated").copied().unwrap_or(0);
        let orientation = rec.per_stream.get("orientation").copied().unwrap_or(0);
        let events = rec.per_stream.get("events").copied().unwrap_or(0);
        println!(
            "\nN = {n}: {} processes, started in {setup_s:.1} s, ran {total_s:.0} s, launch exit {}",
            b.len(),
            status.code().map_or("signal".into(), |c| c.to_string())
        );
        println!(
            "  loss: {} recorded-sequence gaps in {} recorded messages; nodes' input gaps {} and drops {} ({} nodes' last status)",
            rec.gaps, rec.messages, rec.node_gaps, rec.node_dropped, rec.nodes_reporting
        );
        let mut lag = rec.orientation_lag_ms.clone();
        lag.sort_by(f64::total_cmp);
        let q = |p: f64| {
            lag.get(((lag.len().max(1) - 1) as f64 * p) as usize)
                .copied()
                .unwrap_or(f64::NAN)
        };
        println!(
            "  lag from a sample's stamp to its orientation in the recorder, ms: p50 {:.0}, p95 {:.0}, p99 {:.0}, max {:.0}",
            q(0.5),
            q(0.95),
            q(0.99),
            q(1.0)
        );
        println!(
            "  recorded: imu/raw {raw}, imu/calibrated {calibrated}, orientation {orientation}, events {events} ({:.0} raw samples/s per unit)",
            raw as f64 / n as f64 / cli.seconds
        );
        println!(
            "  CPU (% of one core, steady {elapsed:.0} s): all {:.0} %, per device {:.1} %; router+launcher {:.1}, recorder {:.1}",
            share(""),
            share("") / n as f64,
            share("launcher+router"),
            share("recorder"),
        );
        println!(
            "  per device by role: {}",
            ROLES
                .iter()
                .map(|r| format!("{r} {:.2}", share(r) / n as f64))
                .collect::<Vec<_>>()
                .join(", ")
        );
        println!(
            "  memory: {:.0} MB resident in all, {:.1} MB per device",
            rss as f64 / 1e6,
            rss as f64 / 1e6 / n as f64
        );
        if !status.success() {
            println!(
                "  the launch failed: see {}",
                dir.join("launch.log").display()
            );
        }
    }
    Ok(())
}
