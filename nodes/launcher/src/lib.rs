//! The launcher: embeds the Zenoh router, starts every node of a launch file as its own
//! process, prefixes their logs, restarts them per policy and stops them in reverse order
//! (so a recorder listed first is stopped last and finishes its file).
//! ~630 lines: the supervision loop and the graph check read the same launch file and processes.
pub mod spec;

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, bail};
use gait_runtime::{BusArgs, Role, bus_config};
use gait_schemas::v1::StatusLevel;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::Command;
use tokio::sync::mpsc;
use zenoh::handlers::FifoChannel;

pub use spec::{LaunchFile, NodeSpec, OnExit, Restart};

/// Options of `gait launch`.
#[derive(clap::Args, Debug, Clone)]
pub struct LaunchArgs {
    /// Launch file (YAML)
    pub file: PathBuf,
    /// Only validate the launch file (syntax, unknown keys, executables) and exit
    #[arg(long)]
    pub check: bool,
    /// Seconds a node may take to stop after SIGINT before it is killed
    #[arg(long, default_value_t = 15.0)]
    pub stop_timeout: f64,
    #[command(flatten)]
    pub bus: BusArgs,
}

/// Validates the launch file and finds every executable; returns them in node order.
pub fn check(path: &Path) -> anyhow::Result<(LaunchFile, Vec<PathBuf>)> {
    let launch = spec::load(path)?;
    let mut bins = Vec::new();
    let mut missing = Vec::new();
    for node in &launch.nodes {
        match spec::resolve_bin(&node.bin) {
            Some(p) => bins.push(p),
            None => missing.push(format!(
                "node `{}`: executable `{}` not found (next to this program, on PATH, or as a path); build it with `cargo build --bins`",
                node.id, node.bin
            )),
        }
    }
    for node in &launch.nodes {
        if let Some(config) = &node.zenoh_config
            && let Err(e) = zenoh::Config::from_file(config)
        {
            missing.push(format!(
                "node `{}`: zenoh_config {}: {e}",
                node.id,
                config.display()
            ));
        }
    }
    if !missing.is_empty() {
        bail!("{}: {}", path.display(), missing.join("\n  "));
    }
    Ok((launch, bins))
}

/// What a node reads and writes, (device, stream), as it says (`--wiring`) or as the launch
/// file declares.
#[derive(Debug, Default)]
struct NodeWiring {
    inputs: Option<Vec<(String, String)>>,
    outputs: Option<Vec<(String, String)>>,
}

/// Asks one of our nodes for its wiring with its options from the launch file: it checks them
/// as it would at start-up. `Ok(None)`: the executable does not describe itself.
fn described_wiring(
    node: &NodeSpec,
    bin: &Path,
    device: &str,
) -> Result<Option<NodeWiring>, String> {
    let ours = bin
        .file_name()
        .is_some_and(|n| n.to_string_lossy().starts_with("gait"));
    if !ours {
        return Ok(None);
    }
    let mut child = std::process::Command::new(bin)
        .args(node.command_args())
        .arg("--wiring")
        .env("GAIT_DEVICE", device)
        .env_remove("GAIT_ZENOH_CONNECT")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot run {}: {e}", bin.display()))?;
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if std::time::Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(20))
            }
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                return Err("did not answer --wiring within 10 s".into());
            }
        }
    }
    let out = child
        .wait_with_output()
        .map_err(|e| format!("cannot read its answer: {e}"))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        if stderr.contains("'--wiring'") {
            return Ok(None);
        }
        let first = stderr
            .lines()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("(no message)");
        return Err(format!("refuses its options: {}", first.trim()));
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .map_err(|e| format!("--wiring did not print JSON: {e}"))?;
    let keys = |k: &str| -> Option<Vec<(String, String)>> {
        v[k].as_array().map(|l| {
            l.iter()
                .filter_map(|s| s["key"].as_str().and_then(split_key))
                .collect()
        })
    };
    Ok(Some(NodeWiring {
        inputs: keys("inputs"),
        outputs: keys("outputs"),
    }))
}

/// (device, stream) of a key `gait/<device>/<stream>`.
fn split_key(key: &str) -> Option<(String, String)> {
    let rest = key
        .strip_prefix(gait_schemas::topics::ROOT)?
        .strip_prefix('/')?;
    let (device, stream) = rest.split_once('/')?;
    Some((device.to_owned(), stream.to_owned()))
}

/// The graph's topic check: every stream a node reads is written by a node of the file. Returns
/// the problems and, when some node's outputs are unknown, a warning instead of the problems
/// that this might explain.
pub fn check_topics(launch: &LaunchFile, bins: &[PathBuf]) -> (Vec<String>, Vec<String>) {
    let mut problems = Vec::new();
    let mut warnings = Vec::new();
    let mut wirings = Vec::new();
    for (node, bin) in launch.nodes.iter().zip(bins) {
        let device = node.device.clone().unwrap_or_else(|| launch.device.clone());
        let under_device = |l: &Option<Vec<String>>| {
            l.as_ref().map(|l| {
                l.iter()
                    .map(|s| (device.clone(), s.clone()))
                    .collect::<Vec<_>>()
            })
        };
        let declared = NodeWiring {
            inputs: under_device(&node.inputs),
            outputs: under_device(&node.outputs),
        };
        let wiring = match described_wiring(node, bin, &device) {
            Err(e) => {
                problems.push(format!("node `{}`: {e}", node.id));
                declared
            }
            Ok(None) => declared,
            Ok(Some(said)) => {
                for (what, d, s) in [
                    ("inputs", &declared.inputs, &said.inputs),
                    ("outputs", &declared.outputs, &said.outputs),
                ] {
                    if let (Some(d), Some(s)) = (d, s) {
                        let (mut d, mut s) = (d.clone(), s.clone());
                        d.sort();
                        s.sort();
                        if d != s {
                            fn streams(l: &[(String, String)]) -> Vec<&str> {
                                l.iter().map(|(_, s)| s.as_str()).collect()
                            }
                            problems.push(format!(
                                "node `{}`: declares {what} {:?} but its executable has {:?}",
                                node.id,
                                streams(&d),
                                streams(&s)
                            ));
                        }
                    }
                }
                said
            }
        };
        wirings.push((node.id.clone(), wiring));
    }
    let written: std::collections::BTreeSet<&(String, String)> = wirings
        .iter()
        .flat_map(|(_, w)| w.outputs.iter().flatten())
        .collect();
    let unknown: Vec<&str> = wirings
        .iter()
        .filter(|(_, w)| w.outputs.is_none())
        .map(|(id, _)| id.as_str())
        .collect();
    for (id, w) in &wirings {
        for input in w.inputs.iter().flatten() {
            if !written.contains(input) {
                let message = format!(
                    "node `{id}` reads {}, which no node of the file writes",
                    gait_schemas::topics::key(&input.0, &input.1)
                );
                if unknown.is_empty() {
                    problems.push(message);
                } else {
                    warnings.push(format!(
                        "{message} (unless {} does: declare its `outputs:`)",
                        unknown.join(", ")
                    ));
                }
            }
        }
    }
    (problems, warnings)
}

/// Endpoints a node uses to reach a router that listens on `listen` (wildcards become loopback).
fn connect_endpoints(listen: &[String]) -> Vec<String> {
    listen
        .iter()
        .map(|e| e.replace("0.0.0.0", "127.0.0.1").replace("[::]", "[::1]"))
        .collect()
}

/// How the launcher's nodes reach its router: its endpoints and, when it has one, its config file
/// (the credentials and certificates it asks of its clients).
struct NodeBus {
    connect: String,
    config: Option<PathBuf>,
}

enum Event {
    Exited {
        index: usize,
        success: bool,
        code: String,
    },
    Signal,
}

struct Running {
    /// Process id while the node runs.
    pid: Option<u32>,
    restarts: u32,
}

/// Runs a launch file until Ctrl-C/SIGTERM, a node with `on_exit: shutdown` finishing, or a
/// node failing for good. Returns an error if a node failed.
pub async fn run(args: LaunchArgs) -> anyhow::Result<()> {
    let (launch, bins) = check(&args.file)?;
    if args.check {
        let (problems, warnings) = check_topics(&launch, &bins);
        for w in &warnings {
            eprintln!("warning: {w}");
        }
        if !problems.is_empty() {
            bail!("{}: {}", args.file.display(), problems.join("\n  "));
        }
        gait_runtime::print_line(&format!(
            "{}: OK — {} node(s): {}",
            args.file.display(),
            launch.nodes.len(),
            launch
                .nodes
                .iter()
                .zip(&bins)
                .map(|(n, b)| format!("{} ({})", n.id, b.display()))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        return Ok(());
    }
    let launch_file = std::fs::canonicalize(&args.file).unwrap_or_else(|_| args.file.clone());
    let mut router_args = args.bus.clone();
    if router_args.listen.is_empty() && !launch.router.listen.is_empty() {
        router_args.listen = launch.router.listen.clone();
    }
    if router_args.zenoh_config.is_none() {
        router_args.zenoh_config = launch.router.config.clone();
    }
    let router_config = bus_config(&router_args, Role::Router)?;
    let listen = gait_runtime::router_listen_endpoints(&router_config);
    // The nodes get the router's config file too: the credentials and certificates it asks for.
    let node_config = match &router_args.zenoh_config {
        Some(path) => Some(
            std::fs::canonicalize(path)
                .with_context(|| format!("cannot read the Zenoh config {}", path.display()))?,
        ),
        None => None,
    };
    let router = zenoh::open(router_config)
        .await
        .map_err(|e| {
            anyhow::anyhow!(
                "cannot start the Zenoh router on {}: {e}\n  (is another `gait launch` or zenohd using it? choose another endpoint with --listen tcp/127.0.0.1:PORT)",
                listen.join(",")
            )
        })?;
    tracing::info!("router listening on {}", listen.join(","));
    let bus = NodeBus {
        connect: connect_endpoints(&listen).join(","),
        config: node_config,
    };

    // The launcher's own status on the bus (`gait/<device>/status/launcher`, 1 Hz): every
    // node's restarts and last exit, so a restart shows in the recording and in Foxglove, not
    // only on the launcher's terminal.
    let supervision = Arc::new(gait_runtime::Counters::default());
    supervision.report(StatusLevel::Ok, "all nodes running");
    let _status = gait_runtime::StatusTask::on_session(
        &router,
        &launch.device,
        "launcher",
        supervision.clone(),
    )
    .await?;
    let (events_tx, mut events) = mpsc::unbounded_channel::<Event>();
    {
        let tx = events_tx.clone();
        tokio::spawn(async move {
            gait_runtime::shutdown_signal().await;
            let _ = tx.send(Event::Signal);
        });
    }

    let mut running: Vec<Running> = Vec::new();
    let mut failure: Option<String> = None;
    for (index, node) in launch.nodes.iter().enumerate() {
        let ready = if node.wait_ready {
            let key = format!("gait/*/status/{}", node.id);
            Some(
                router
                    .declare_subscriber(key)
                    .with(FifoChannel::new(4))
                    .await
                    .map_err(|e| anyhow::anyhow!("{e}"))?,
            )
        } else {
            None
        };
        let pid = spawn(
            &launch,
            node,
            &bins[index],
            &bus,
            &launch_file,
            index,
            &events_tx,
        )
        .with_context(|| format!("starting node `{}`", node.id))?;
        running.push(Running {
            pid: Some(pid),
            restarts: 0,
        });
        if let Some(sub) = ready {
            let timeout = Duration::from_secs_f64(node.ready_timeout_s);
            tokio::select! {
                r = tokio::time::timeout(timeout, sub.recv_async()) => {
                    if r.is_err() {
                        tracing::warn!("node `{}` sent no status within {:.0} s; going on", node.id, node.ready_timeout_s);
                    }
                }
                Some(event) = events.recv() => {
                    // A node ended (or Ctrl-C) while we waited: handle it below like any event.
                    if let Some(reason) = handle(event, &launch, &bins, &bus, &launch_file, &mut running, &events_tx, &supervision).await {
                        failure = reason.err();
                        stop_all(&mut running, &mut events, &launch, args.stop_timeout).await;
                        let _ = router.close().await;
                        return finish(failure);
                    }
                }
            }
        }
    }
    tracing::info!("all {} node(s) started", launch.nodes.len());
    while let Some(event) = events.recv().await {
        if let Some(reason) = handle(
            event,
            &launch,
            &bins,
            &bus,
            &launch_file,
            &mut running,
            &events_tx,
            &supervision,
        )
        .await
        {
            failure = reason.err();
            break;
        }
    }
    stop_all(&mut running, &mut events, &launch, args.stop_timeout).await;
    let _ = router.close().await;
    finish(failure)
}

/// A node's exit as a number for the status: its exit code, or minus the signal that ended it.
fn exit_number(code: &str) -> Option<f64> {
    let digits = |s: &str| {
        s.chars()
            .skip_while(|c| !c.is_ascii_digit())
            .take_while(|c| c.is_ascii_digit())
            .collect::<String>()
            .parse::<f64>()
            .ok()
    };
    if code.contains("signal") {
        digits(code).map(|n| -n)
    } else {
        digits(code)
    }
}

fn finish(failure: Option<String>) -> anyhow::Result<()> {
    match failure {
        Some(f) => bail!("{f}"),
        None => Ok(()),
    }
}

/// Reacts to an event; `Some(Ok)` = stop everything normally, `Some(Err)` = stop with a failure.
// The launcher's whole state, passed as it is rather than bundled for this one function.
#[allow(clippy::too_many_arguments)]
async fn handle(
    event: Event,
    launch: &LaunchFile,
    bins: &[PathBuf],
    bus: &NodeBus,
    launch_file: &Path,
    running: &mut [Running],
    events: &mpsc::UnboundedSender<Event>,
    supervision: &gait_runtime::Counters,
) -> Option<Result<(), String>> {
    let (index, success, code) = match event {
        Event::Signal => return Some(Ok(())),
        Event::Exited {
            index,
            success,
            code,
        } => (index, success, code),
    };
    let node = &launch.nodes[index];
    running[index].pid = None;
    let restart = match node.restart {
        Restart::Never => false,
        Restart::OnFailure => !success,
        Restart::Always => true,
    };
    if let Some(number) = exit_number(&code) {
        supervision.set(&format!("last_exit.{}", node.id), number);
    }
    if restart && running[index].restarts < node.max_restarts {
        running[index].restarts += 1;
        supervision.set(
            &format!("restarts.{}", node.id),
            running[index].restarts as f64,
        );
        supervision.count("restarts", 1.0);
        supervision.report(
            StatusLevel::Warn,
            format!(
                "node `{}` exited ({code}); restart {}/{}",
                node.id, running[index].restarts, node.max_restarts
            ),
        );
        tracing::warn!(
            "node `{}` exited ({code}); restart {}/{} in {:.1} s",
            node.id,
            running[index].restarts,
            node.max_restarts,
            node.restart_delay_s
        );
        tokio::time::sleep(Duration::from_secs_f64(node.restart_delay_s)).await;
        match spawn(launch, node, &bins[index], bus, launch_file, index, events) {
            Ok(pid) => running[index].pid = Some(pid),
            Err(e) => {
                return Some(Err(format!(
                    "node `{}` could not be restarted: {e:#}",
                    node.id
                )));
            }
        }
        return None;
    }
    if !success {
        return Some(Err(format!(
            "node `{}` failed ({code}); stopping the launch",
            node.id
        )));
    }
    tracing::info!("node `{}` finished", node.id);
    match node.on_exit {
        OnExit::Shutdown => Some(Ok(())),
        OnExit::Ignore => None,
    }
}

fn spawn(
    launch: &LaunchFile,
    node: &NodeSpec,
    bin: &Path,
    bus: &NodeBus,
    launch_file: &Path,
    index: usize,
    events: &mpsc::UnboundedSender<Event>,
) -> anyhow::Result<u32> {
    // The node's own config (its own login in a secured lab), else the router's.
    let config = match &node.zenoh_config {
        Some(path) => Some(std::fs::canonicalize(path).with_context(|| {
            format!(
                "node `{}`: cannot read its Zenoh config {}",
                node.id,
                path.display()
            )
        })?),
        None => bus.config.clone(),
    };
    let mut command = Command::new(bin);
    command
        .args(node.command_args())
        .envs(&node.env)
        .env("GAIT_ZENOH_CONNECT", &bus.connect)
        .env_remove("GAIT_ZENOH_LISTEN")
        .env_remove("GAIT_ZENOH_CONFIG")
        .envs(config.iter().map(|c| ("GAIT_ZENOH_CONFIG", c)))
        .env(
            "GAIT_DEVICE",
            node.device.as_deref().unwrap_or(&launch.device),
        )
        .env("GAIT_NODE_NAME", &node.id)
        .env("GAIT_LAUNCH_FILE", launch_file)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        // Own process group: a terminal's Ctrl-C reaches only the launcher, which stops the
        // nodes in order; and the nodes die with the launcher if it is killed.
        .process_group(0)
        .kill_on_drop(true);
    // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        command.pre_exec(|| {
            nix::sys::prctl::set_pdeathsig(Signal::SIGTERM).map_err(std::io::Error::from)
        });
    }
    let mut child = command
        .spawn()
        .with_context(|| format!("cannot execute {}", bin.display()))?;
    tracing::info!("started `{}` (pid {})", node.id, child.id().unwrap_or(0));
    if let Some(out) = child.stdout.take() {
        tokio::spawn(prefix_lines(node.id.clone(), out, false));
    }
    if let Some(err) = child.stderr.take() {
        tokio::spawn(prefix_lines(node.id.clone(), err, true));
    }
    let pid = child.id().context("the node exited at once")?;
    let tx = events.clone();
    tokio::spawn(async move {
        let (success, code) = match child.wait().await {
            Ok(status) if status.success() => (true, status.to_string()),
            Ok(status) => (false, status.to_string()),
            Err(e) => (false, e.to_string()),
        };
        let _ = tx.send(Event::Exited {
            index,
            success,
            code,
        });
    });
    Ok(pid)
}

async fn prefix_lines(id: String, stream: impl tokio::io::AsyncRead + Unpin, stderr: bool) {
    let mut lines = BufReader::new(stream).lines();
    while let Ok(Some(line)) = lines.next_line().await {
        if stderr {
            eprintln!("[{id}] {line}");
        } else {
            gait_runtime::print_line(&format!("[{id}] {line}"));
        }
    }
}

/// Stops the nodes in reverse start order: SIGINT, then SIGKILL after `timeout` seconds.
async fn stop_all(
    running: &mut [Running],
    events: &mut mpsc::UnboundedReceiver<Event>,
    launch: &LaunchFile,
    timeout: f64,
) {
    for index in (0..running.len()).rev() {
        let Some(pid) = running[index].pid else {
            continue;
        };
        let id = &launch.nodes[index].id;
        let _ = kill(Pid::from_raw(pid as i32), Signal::SIGINT);
        let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(timeout);
        while running[index].pid.is_some() {
            match tokio::time::timeout_at(deadline, events.recv()).await {
                Ok(Some(Event::Exited { index: i, code, .. })) => {
                    running[i].pid = None;
                    tracing::info!("stopped `{}` ({code})", launch.nodes[i].id);
                }
                Ok(Some(Event::Signal)) => {}
                Ok(None) => break,
                Err(_) => {
                    tracing::warn!("`{id}` did not stop within {timeout} s: killing it");
                    let _ = kill(Pid::from_raw(pid as i32), Signal::SIGKILL);
                    // Give the kernel a moment to reap it.
                    if let Ok(Some(Event::Exited { index: i, .. })) =
                        tokio::time::timeout(Duration::from_secs(2), events.recv()).await
                    {
                        running[i].pid = None;
                    }
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exits_as_numbers() {
        assert_eq!(exit_number("exit status: 3"), Some(3.0));
        assert_eq!(exit_number("signal: 9 (SIGKILL)"), Some(-9.0));
        assert_eq!(exit_number("No such process"), None);
    }
}
