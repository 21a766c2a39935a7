//! What the benchmarks share: the processes of a running `gait launch`, from /proc.
use std::path::{Path, PathBuf};

use anyhow::Context;

/// `gait` in `bin_dir`, else beside this executable (the release build's).
pub fn gait_executable(bin_dir: Option<&Path>) -> anyhow::Result<PathBuf> {
    let dir = match bin_dir {
        Some(d) => d.to_owned(),
        None => std::env::current_exe()?
            .parent()
            .context("executable folder")?
            .to_owned(),
    };
    let gait = dir.join("gait");
    anyhow::ensure!(
        gait.is_file(),
        "{} is missing: cargo build --release --workspace --bins",
        gait.display()
    );
    Ok(gait)
}

/// A TCP port on 127.0.0.1 that was free a moment ago (the launch's router).
pub fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// CPU seconds (user + system) and resident memory of a process, from /proc.
pub fn proc_stat(pid: u32) -> Option<(String, u32, f64, u64)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let (comm_end, rest) = (stat.rfind(')')?, &stat[stat.rfind(')')? + 2..]);
    let comm = stat[stat.find('(')? + 1..comm_end].to_owned();
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ppid: u32 = f.get(1)?.parse().ok()?;
    // utime, stime are fields 14 and 15 of stat (11 and 12 after the state).
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    let rss_pages: u64 = f.get(21)?.parse().ok()?;
    Some((comm, ppid, ticks / 100.0, rss_pages * 4096))
}

/// The launcher and its children: (role, CPU s, RSS bytes) each.
pub fn graph(launcher: u32) -> Vec<(String, f64, u64)> {
    let mut out = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in dir.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Some((_, ppid, cpu, rss)) = proc_stat(pid) else {
            continue;
        };
        if pid != launcher && ppid != launcher {
            continue;
        }
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let args: Vec<String> = cmdline
            .split(|&b| b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let exe = args
            .first()
            .and_then(|a| Path::new(a).file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let role = if pid == launcher {
            "launcher+router".to_owned()
        } else if args.get(1).is_some_and(|a| a == "sim") {
            "sim".to_owned()
        } else {
            exe.trim_start_matches("gait-").to_owned()
        };
        out.push((role, cpu, rss));
    }
    out
}
