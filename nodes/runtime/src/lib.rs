//! The node runtime: what every gait node shares.
//!
//! - [`BusArgs`] / [`bus_config`]: the Zenoh configuration (client of a loopback router by default,
//!   no multicast, overridable with `--connect`, `--listen` or a Zenoh config file);
//! - [`Node`]: one Zenoh session per process, typed [`Publisher`]s and [`Inbox`]es (subscribers)
//!   that stamp and check per-topic sequence numbers;
//! - [`runner`]: the loop of every processing node ([`NodeOperator`]: its inputs, outputs, push
//!   and finish);
//! - [`status`]: the 1 Hz `NodeStatus` heartbeat;
//! - [`shutdown_signal`]: SIGINT / SIGTERM.
//!
//! Key expressions are `gait/<device>/<stream>` ([`keys`]).

pub mod bus;
pub mod config;
pub mod keys;
pub mod pacing;
pub mod runner;
pub mod status;

pub use bus::{Inbox, Publisher, RawPublisher, Received, SequenceTracker, schema_of};
pub use config::{BusArgs, DEFAULT_ROUTER_ENDPOINT, Role, bus_config, router_listen_endpoints};
pub use pacing::Pacer;
pub use runner::{NodeArgs, NodeCommand, NodeOperator, Outbox, Wiring, node_main, print_wiring};
pub use status::{Counters, StatusTask};

use std::sync::Arc;

use gait_schemas::BusMessage;

/// Errors of the runtime. Zenoh's own error is a boxed trait object; it is kept as text.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("zenoh configuration: {0}")]
    Config(String),
    #[error("cannot read zenoh config file {path}: {reason}")]
    ConfigFile { path: String, reason: String },
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("invalid key expression `{0}`: {1}")]
    KeyExpr(String, String),
}

pub(crate) fn zerr(e: impl std::fmt::Display) -> BusError {
    BusError::Zenoh(e.to_string())
}

/// Version string reported in status messages and recordings.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// One node process: its Zenoh session, identity and counters.
pub struct Node {
    pub session: zenoh::Session,
    pub name: String,
    pub device: String,
    pub counters: Arc<Counters>,
}

impl Node {
    /// Opens the session. In client mode this waits until the router is reachable.
    pub async fn open(name: &str, device: &str, args: &BusArgs) -> Result<Node, BusError> {
        keys::check_device_id(device)?;
        let config = bus_config(args, Role::Client)?;
        tracing::info!(
            node = name,
            device,
            connect = ?args.connect_endpoints(),
            "opening zenoh session (waits for the router)"
        );
        // A router that refuses this client (or is not there) keeps Zenoh's open retrying, and
        // it blocks its thread while it does: on a task of its own, SIGINT / SIGTERM end the
        // wait (also where the shell ignores SIGINT for the process).
        let open = tokio::spawn(async move { zenoh::open(config).await });
        let session = tokio::select! {
            session = open => session.map_err(zerr)?.map_err(zerr)?,
            () = shutdown_signal() => {
                return Err(BusError::Zenoh(format!(
                    "stopped while waiting for the router at {} (not there, or it refuses this client: check the Zenoh config's user, password and certificates)",
                    args.connect_endpoints().join(", ")
                )));
            }
        };
        Ok(Node {
            session,
            name: name.to_owned(),
            device: device.to_owned(),
            counters: Arc::new(Counters::default()),
        })
    }

    /// Typed publisher on `topic` of this node's device.
    pub async fn publisher<T: BusMessage>(
        &self,
        topic: gait_schemas::topics::Topic<T>,
    ) -> Result<Publisher<T>, BusError> {
        let key = topic.key(&self.device);
        Publisher::declare(&self.session, &key, &self.device, self.counters.clone()).await
    }

    /// Publisher of already-encoded messages of schema `schema` on an arbitrary key.
    pub async fn raw_publisher(&self, key: &str, schema: &str) -> Result<RawPublisher, BusError> {
        RawPublisher::declare(&self.session, key, schema, self.counters.clone()).await
    }

    /// Typed subscriber on `key` (any key expression, e.g. `gait/*/imu/raw`).
    pub async fn inbox<T: BusMessage>(&self, key: &str) -> Result<Inbox<T>, BusError> {
        Inbox::declare(&self.session, key, self.counters.clone()).await
    }

    /// Starts publishing `NodeStatus` at 1 Hz on `gait/<device>/status/<node>`.
    pub async fn start_status(&self) -> Result<StatusTask, BusError> {
        StatusTask::start(self).await
    }

    /// Closes the session (after the last put: delivery of queued messages is flushed first).
    pub async fn close(self) -> Result<(), BusError> {
        self.session.close().await.map_err(zerr)
    }
}

/// Resolves when the process receives SIGINT (Ctrl-C) or SIGTERM.
pub async fn shutdown_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let (Ok(mut int), Ok(mut term)) = (
        signal(SignalKind::interrupt()),
        signal(SignalKind::terminate()),
    ) else {
        // Without signal handlers the process still dies on the default action.
        std::future::pending::<()>().await;
        return;
    };
    tokio::select! {
        _ = int.recv() => tracing::info!("SIGINT: shutting down"),
        _ = term.recv() => tracing::info!("SIGTERM: shutting down"),
    }
}

/// Logs to stderr; `RUST_LOG` overrides the default filter.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new("info,zenoh=warn,zenoh_transport=warn")
    });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .try_init();
}

/// Runs an executable's async `main` on a new runtime and sets the exit code from its result.
/// The runtime's end is not awaited past a second: a Zenoh open stopped while it retried
/// still holds a thread, which would keep the process from exiting.
pub fn block_on_main(
    main: impl std::future::Future<Output = anyhow::Result<()>>,
) -> std::process::ExitCode {
    let runtime = match tokio::runtime::Runtime::new() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let result = runtime.block_on(main);
    runtime.shutdown_timeout(std::time::Duration::from_secs(1));
    exit_code(result)
}

/// One heap arena for this process (glibc; before its threads start). glibc gives threads
/// that allocate arenas of their own (up to eight per core) and hands little of them back: a
/// day replayed at full speed grew the recorder's resident memory 36 → 72 MB (50 → 77 MB in
/// another run), with one arena 31 → 34 MB (`gait-bench-memory`). `MALLOC_ARENA_MAX` in the
/// environment still decides.
pub fn one_malloc_arena() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if std::env::var_os("MALLOC_ARENA_MAX").is_none() {
        // SAFETY: sets one of the allocator's parameters; nothing else runs yet.
        unsafe {
            libc::mallopt(libc::M_ARENA_MAX, 1);
        }
    }
}

/// A line of a node's log on standard output. Nothing is lost if no one reads it any more (the
/// reader of the pipe quit): the node's data path goes on, where `println!` would panic.
pub fn print_line(line: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}").and_then(|()| out.flush());
}

/// Ends a node's `main`: prints the error chain (not a backtrace) and sets the exit code.
pub fn exit_code(result: anyhow::Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
