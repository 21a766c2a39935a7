//! What the benchmarks share: the processes of a running `gait launch`, from /proc, and what its
//! recording says was lost.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use gait_schemas::v1::{Header, NodeStatus};
use prost::Message;

/// The first field of every gait message.
#[derive(Clone, PartialEq, prost::Message)]
struct HeaderOnly {
    #[prost(message, optional, tag = "1")]
    header: Option<Header>,
}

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

/// What a benchmark's recording says about the graph that made it.
#[derive(Default)]
pub struct Recorded {
    pub messages: u64,
    pub gaps: u64,
    pub per_stream: BTreeMap<String, u64>,
    /// The recorder's log time minus the sample's stamp of the orientation messages, ms.
    pub orientation_lag_ms: Vec<f64>,
    pub node_gaps: u64,
    pub node_dropped: u64,
    pub nodes_reporting: usize,
}

/// The first recording of `dir`: messages per stream, the gaps in every recorded stream's
/// sequence numbers, the orientation's lag behind its stamps, and what every node's last status
/// says it lost.
pub fn read_recording(dir: &Path) -> anyhow::Result<Recorded> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    let Some(file) = files.first() else {
        bail!("no recording in {}", dir.display())
    };
    let recording = gait_io::Recording::open(file)?;
    let mut r = Recorded::default();
    let mut last_seq: BTreeMap<String, u64> = BTreeMap::new();
    let mut last_status: BTreeMap<String, NodeStatus> = BTreeMap::new();
    recording.visit(|m| {
        r.messages += 1;
        let stream = m.topic.splitn(3, '/').nth(2).unwrap_or("").to_owned();
        *r.per_stream.entry(stream).or_default() += 1;
        if m.schema == "gait.v1.NodeStatus" {
            let s = NodeStatus::decode(m.data)?;
            last_status.insert(m.topic.to_owned(), s);
        }
        let header = HeaderOnly::decode(m.data).ok().and_then(|h| h.header);
        if m.topic.ends_with("/orientation")
            && let Some(stamp) = header
                .as_ref()
                .and_then(|h| h.stamp.as_ref())
                .and_then(gait_schemas::time::ns_from_timestamp)
        {
            r.orientation_lag_ms
                .push((m.log_time as f64 - stamp as f64) * 1e-6);
        }
        if let Some(seq) = header.map(|h| h.seq)
            && let Some(last) = last_seq.insert(m.topic.to_owned(), seq)
            && seq > last + 1
        {
            r.gaps += seq - last - 1;
        }
        Ok(())
    })?;
    for s in last_status.values() {
        r.node_gaps += s.sequence_gaps;
        r.node_dropped += s.dropped;
        r.nodes_reporting += 1;
    }
    Ok(r)
}
