//! Node health: counters every node updates, published at 1 Hz as `gait.v1.NodeStatus`.
use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use gait_schemas::time::timestamp_from_ns;
use gait_schemas::v1::{Header, NodeStatus, StatusLevel};
use tokio::task::JoinHandle;

use crate::{BusError, Node, Publisher, keys};

#[derive(Debug, Default)]
pub struct Counters {
    pub messages_in: AtomicU64,
    pub messages_out: AtomicU64,
    pub sequence_gaps: AtomicU64,
    pub decode_errors: AtomicU64,
    pub dropped: AtomicU64,
    named: Mutex<BTreeMap<String, f64>>,
    level: Mutex<(i32, String)>,
}

impl Counters {
    /// Adds to a node-specific counter (e.g. `bytes_written`).
    pub fn count(&self, name: &str, delta: f64) {
        if let Ok(mut named) = self.named.lock() {
            *named.entry(name.to_owned()).or_default() += delta;
        }
    }

    /// Sets a node-specific gauge (e.g. `queue_depth`).
    pub fn set(&self, name: &str, value: f64) {
        if let Ok(mut named) = self.named.lock() {
            named.insert(name.to_owned(), value);
        }
    }

    pub fn named(&self) -> BTreeMap<String, f64> {
        self.named.lock().map(|n| n.clone()).unwrap_or_default()
    }

    /// Sets the level and message reported from now on.
    pub fn report(&self, level: StatusLevel, message: impl Into<String>) {
        if let Ok(mut l) = self.level.lock() {
            *l = (level as i32, message.into());
        }
    }

    /// A status message from the counters (rates are filled in by the status task).
    pub fn snapshot(&self, node: &str) -> NodeStatus {
        let (level, message) = self.level.lock().map(|l| l.clone()).unwrap_or_default();
        NodeStatus {
            node: node.to_owned(),
            level,
            message,
            messages_in: self.messages_in.load(Ordering::Relaxed),
            messages_out: self.messages_out.load(Ordering::Relaxed),
            sequence_gaps: self.sequence_gaps.load(Ordering::Relaxed),
            decode_errors: self.decode_errors.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
            counters: self.named().into_iter().collect(),
            version: crate::VERSION.to_owned(),
            ..Default::default()
        }
    }
}

/// The 1 Hz status publisher of a node; stops when dropped.
pub struct StatusTask {
    handle: JoinHandle<()>,
}

impl StatusTask {
    pub(crate) async fn start(node: &Node) -> Result<StatusTask, BusError> {
        Self::on_session(
            &node.session,
            &node.device,
            &node.name,
            node.counters.clone(),
        )
        .await
    }

    /// The same for what is no [`Node`] (the launcher, on its router's session).
    pub async fn on_session(
        session: &zenoh::Session,
        device: &str,
        name: &str,
        counters: std::sync::Arc<Counters>,
    ) -> Result<StatusTask, BusError> {
        let mut publisher: Publisher<NodeStatus> = Publisher::declare(
            session,
            &keys::status(device, name),
            device,
            // Status messages are not counted as the node's output.
            std::sync::Arc::new(Counters::default()),
        )
        .await?;
        let name = name.to_owned();
        let handle = tokio::spawn(async move {
            let started = Instant::now();
            let mut ticker = tokio::time::interval(Duration::from_secs(1));
            let (mut last_in, mut last_out, mut last_t) = (0u64, 0u64, Instant::now());
            loop {
                ticker.tick().await;
                let mut status = counters.snapshot(&name);
                let dt = last_t.elapsed().as_secs_f64().max(1e-3);
                status.input_rate_hz = (status.messages_in - last_in) as f64 / dt;
                status.output_rate_hz = (status.messages_out - last_out) as f64 / dt;
                status.uptime_s = started.elapsed().as_secs_f64();
                (last_in, last_out, last_t) =
                    (status.messages_in, status.messages_out, Instant::now());
                let now_ns = SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos() as u64);
                status.header = Some(Header {
                    stamp: Some(timestamp_from_ns(now_ns)),
                    ..Default::default()
                });
                if let Err(e) = publisher.put(&mut status).await {
                    tracing::warn!("status not published: {e}");
                }
            }
        });
        Ok(StatusTask { handle })
    }
}

impl Drop for StatusTask {
    fn drop(&mut self) {
        self.handle.abort();
    }
}
