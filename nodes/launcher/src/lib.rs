//! The launcher: embeds the Zenoh router, starts every node of a launch file as its own
//! process, prefixes their logs, restarts them per policy and stops them in reverse order
//! (so a recorder listed first is stopped last and finishes its file).
pub mod spec;

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use anyhow::{Context, bail};
use gait_runtime::{BusArgs, Role, bus_config};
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
    if !missing.is_empty() {
        bail!("{}: {}", path.display(), missing.join("\n  "));
    }
    Ok((launch, bins))
}

/// Endpoints a node uses to reach a router that listens on `listen` (wildcards become loopback).
fn connect_endpoints(listen: &[String]) -> Vec<String> {
    listen
        .iter()
        .map(|e| e.replace("0.0.0.0", "127.0.0.1").replace("[::]", "[::1]"))
        .collect()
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
        println!(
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
        );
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
    let listen = router_args.listen_endpoints();
    let router = zenoh::open(bus_config(&router_args, Role::Router)?)
        .await
        .map_err(|e| {
            anyhow::anyhow!(
                "cannot start the Zenoh router on {}: {e}\n  (is another `gait launch` or zenohd using it? choose another endpoint with --listen tcp/127.0.0.1:PORT)",
                listen.join(",")
            )
        })?;
    tracing::info!("router listening on {}", listen.join(","));
    let connect = connect_endpoints(&listen).join(",");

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
            &connect,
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
                    if let Some(reason) = handle(event, &launch, &bins, &connect, &launch_file, &mut running, &events_tx).await {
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
            &connect,
            &launch_file,
            &mut running,
            &events_tx,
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

fn finish(failure: Option<String>) -> anyhow::Result<()> {
    match failure {
        Some(f) => bail!("{f}"),
        None => Ok(()),
    }
}

/// Reacts to an event; `Some(Ok)` = stop everything normally, `Some(Err)` = stop with a failure.
async fn handle(
    event: Event,
    launch: &LaunchFile,
    bins: &[PathBuf],
    connect: &str,
    launch_file: &Path,
    running: &mut [Running],
    events: &mpsc::UnboundedSender<Event>,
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
    if restart && running[index].restarts < node.max_restarts {
        running[index].restarts += 1;
        tracing::warn!(
            "node `{}` exited ({code}); restart {}/{} in {:.1} s",
            node.id,
            running[index].restarts,
            node.max_restarts,
            node.restart_delay_s
        );
        tokio::time::sleep(Duration::from_secs_f64(node.restart_delay_s)).await;
        match spawn(
            launch,
            node,
            &bins[index],
            connect,
            launch_file,
            index,
            events,
        ) {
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
    connect: &str,
    launch_file: &Path,
    index: usize,
    events: &mpsc::UnboundedSender<Event>,
) -> anyhow::Result<u32> {
    let mut command = Command::new(bin);
    command
        .args(node.command_args())
        .envs(&node.env)
        .env("GAIT_ZENOH_CONNECT", connect)
        .env_remove("GAIT_ZENOH_LISTEN")
        .env_remove("GAIT_ZENOH_CONFIG")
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
            println!("[{id}] {line}");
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
