//! The one loop every processing node runs: subscribe to its inputs, feed them to its operator,
//! publish what it returns, report its counters, and on a stop drain what has arrived, finish
//! and close. A node is its [`NodeOperator`] and a `main` that calls [`node_main`].
use std::future::Future;
use std::pin::Pin;
use std::time::Duration;

use gait_schemas::BusMessage;
use gait_schemas::topics::Topic;
use tokio::sync::mpsc;

use crate::{BusArgs, BusError, Counters, Inbox, Node, RawPublisher};

/// Options every node takes besides its own.
#[derive(clap::Args, Debug, Clone)]
pub struct NodeArgs {
    /// Device id: the node reads and writes `gait/<device>/...`
    #[arg(long, env = "GAIT_DEVICE", default_value = "lb01")]
    pub device: String,
    /// Node name in its status key `gait/<device>/status/<name>` [default: the node's kind]
    #[arg(long, env = "GAIT_NODE_NAME")]
    pub name: Option<String>,
    /// Check the options, print the node's inputs and outputs (JSON) and exit (`gait launch --check`)
    #[arg(long, hide = true)]
    pub wiring: bool,
    #[command(flatten)]
    pub bus: BusArgs,
}

/// A node's own options followed by the common ones (the `gait` subcommand of a node).
#[derive(clap::Args, Debug, Clone)]
pub struct NodeCommand<A: clap::Args> {
    #[command(flatten)]
    pub args: A,
    #[command(flatten)]
    pub node: NodeArgs,
}

/// A node of the graph: a streaming operator between typed topics. It owns no socket and no
/// clock; the runner does.
pub trait NodeOperator: Sized + Send + 'static {
    /// The node's own command-line options.
    type Args: clap::Args + Clone + Send;
    /// One decoded message of any of its inputs.
    type Input: Send + 'static;

    /// Its kind, the default node name (`event-detector`).
    const NAME: &'static str;
    /// One line for `--help`.
    const ABOUT: &'static str;

    /// Builds the operator from its options, for `device`.
    fn new(args: Self::Args, device: &str) -> anyhow::Result<Self>;

    /// What it reads and what it writes.
    fn wiring(&self) -> Wiring<Self::Input>;

    /// Handles one input; what it sends goes out when it returns.
    fn push(&mut self, input: Self::Input, out: &mut Outbox) -> anyhow::Result<()>;

    /// The inputs have ended (a stop): sends what it still holds.
    fn finish(&mut self, _out: &mut Outbox) -> anyhow::Result<()> {
        Ok(())
    }

    /// Called once a second of wall time (messages that are repeated for late joiners).
    fn tick(&mut self, _out: &mut Outbox) {}

    /// Copies its own counters into the node's status.
    fn report(&self, _status: &Counters) {}
}

type Starter<I> = Box<
    dyn for<'a> FnOnce(
            &'a Node,
            mpsc::Sender<I>,
        ) -> Pin<Box<dyn Future<Output = Result<(), BusError>> + Send + 'a>>
        + Send,
>;

/// The topics a node reads (each decoded into its `Input`) and writes.
pub struct Wiring<I> {
    inputs: Vec<(&'static str, String, Starter<I>)>,
    outputs: Vec<(&'static str, String)>,
}

impl<I: Send + 'static> Default for Wiring<I> {
    fn default() -> Self {
        Wiring {
            inputs: Vec::new(),
            outputs: Vec::new(),
        }
    }
}

impl<I: Send + 'static> Wiring<I> {
    pub fn new() -> Self {
        Self::default()
    }

    /// Reads `topic` of the node's device, each message wrapped by `wrap`.
    pub fn input<T: BusMessage + 'static>(mut self, topic: Topic<T>, wrap: fn(T) -> I) -> Self {
        let starter: Starter<I> = Box::new(move |node: &Node, tx: mpsc::Sender<I>| {
            Box::pin(async move {
                let mut inbox: Inbox<T> = node.inbox(&topic.key(&node.device)).await?;
                tokio::spawn(async move {
                    while let Some(r) = inbox.recv().await {
                        if tx.send(wrap(r.message)).await.is_err() {
                            break;
                        }
                    }
                });
                Ok(())
            })
        });
        self.inputs.push((topic.stream(), topic.schema(), starter));
        self
    }

    /// Writes `topic` of the node's device.
    pub fn output<T: BusMessage>(mut self, topic: Topic<T>) -> Self {
        self.outputs.push((topic.stream(), topic.schema()));
        self
    }

    /// (stream, message type) of every input.
    pub fn inputs(&self) -> Vec<(&'static str, String)> {
        self.inputs
            .iter()
            .map(|(s, schema, _)| (*s, schema.clone()))
            .collect()
    }

    /// (stream, message type) of every output.
    pub fn outputs(&self) -> &[(&'static str, String)] {
        &self.outputs
    }
}

/// What an operator sends, numbered per topic, until the runner publishes it.
pub struct Outbox {
    device: String,
    streams: Vec<&'static str>,
    next_seq: Vec<u64>,
    queued: Vec<(usize, Vec<u8>)>,
}

impl Outbox {
    pub fn new(device: &str, outputs: &[(&'static str, String)]) -> Self {
        Outbox {
            device: device.to_owned(),
            streams: outputs.iter().map(|(s, _)| *s).collect(),
            next_seq: vec![0; outputs.len()],
            queued: Vec::new(),
        }
    }

    /// Numbers `message` on `topic` (header.seq from 0, the device id when empty) and queues
    /// it. A topic the node did not declare is a programming error: it is refused.
    pub fn send<T: BusMessage>(&mut self, topic: Topic<T>, mut message: T) -> anyhow::Result<()> {
        let Some(i) = self.streams.iter().position(|s| *s == topic.stream()) else {
            anyhow::bail!(
                "the node sends on `{}` but does not declare it",
                topic.stream()
            );
        };
        message.number(self.next_seq[i], &self.device);
        self.next_seq[i] += 1;
        self.queued.push((i, message.encode_to_vec()));
        Ok(())
    }

    /// The queued messages (output index, bytes), in the order they were sent.
    pub fn take(&mut self) -> std::vec::Drain<'_, (usize, Vec<u8>)> {
        self.queued.drain(..)
    }
}

/// How long a stopping node waits for messages still on their way.
const DRAIN_QUIET: Duration = Duration::from_millis(300);

/// Runs `N` on the bus until SIGINT/SIGTERM or the end of its inputs.
pub async fn run<N: NodeOperator>(command: NodeCommand<N::Args>) -> anyhow::Result<()> {
    let NodeCommand { args, node: common } = command;
    crate::keys::check_device_id(&common.device)?;
    let mut operator = N::new(args, &common.device)?;
    if common.wiring {
        let wiring = operator.wiring();
        let keys = |list: &[(&'static str, String)]| {
            list.iter()
                .map(|(stream, schema)| {
                    (
                        gait_schemas::topics::key(&common.device, stream),
                        schema.clone(),
                    )
                })
                .collect::<Vec<_>>()
        };
        print_wiring(N::NAME, &keys(&wiring.inputs()), &keys(wiring.outputs()));
        return Ok(());
    }
    let name = common.name.clone().unwrap_or_else(|| N::NAME.to_owned());
    let node = Node::open(&name, &common.device, &common.bus).await?;
    let wiring = operator.wiring();
    let (tx, mut rx) = mpsc::channel::<N::Input>(crate::bus::INBOX_CAPACITY);
    let mut publishers: Vec<RawPublisher> = Vec::new();
    for (stream, schema) in &wiring.outputs {
        let key = gait_schemas::topics::key(&common.device, stream);
        publishers.push(node.raw_publisher(&key, schema).await?);
    }
    for (_, _, start) in wiring.inputs {
        start(&node, tx.clone()).await?;
    }
    drop(tx);
    let mut out = Outbox::new(&common.device, &wiring.outputs);
    let _status = node.start_status().await?;
    let shutdown = crate::shutdown_signal();
    tokio::pin!(shutdown);
    let mut tick = tokio::time::interval(Duration::from_secs(1));
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = tick.tick() => operator.tick(&mut out),
            received = rx.recv() => match received {
                Some(input) => {
                    operator.push(input, &mut out)?;
                    operator.report(&node.counters);
                }
                None => break,
            },
        }
        publish(&mut out, &publishers).await?;
    }
    // A stop loses nothing that has arrived: it is processed, then what is held is finished.
    while let Ok(Some(input)) = tokio::time::timeout(DRAIN_QUIET, rx.recv()).await {
        operator.push(input, &mut out)?;
        publish(&mut out, &publishers).await?;
    }
    operator.finish(&mut out)?;
    publish(&mut out, &publishers).await?;
    operator.report(&node.counters);
    tokio::time::sleep(DRAIN_QUIET).await;
    let _ = node.close().await;
    Ok(())
}

/// What `--wiring` prints: the keys a node reads and writes, with their message types, as one
/// JSON line (what `gait launch --check` reads).
pub fn print_wiring(node: &str, inputs: &[(String, String)], outputs: &[(String, String)]) {
    let list = |l: &[(String, String)]| {
        l.iter()
            .map(|(key, schema)| serde_json::json!({"key": key, "schema": schema}))
            .collect::<Vec<_>>()
    };
    let description =
        serde_json::json!({"node": node, "inputs": list(inputs), "outputs": list(outputs)});
    crate::print_line(&description.to_string());
}

async fn publish(out: &mut Outbox, publishers: &[RawPublisher]) -> Result<(), BusError> {
    for (i, bytes) in out.take() {
        publishers[i].put(bytes).await?;
    }
    Ok(())
}

/// The `main` of a node's own executable (`gait-event-detector`): parses its options, runs it,
/// prints an error chain and sets the exit code.
pub fn node_main<N: NodeOperator>(binary: &'static str) -> std::process::ExitCode {
    use clap::{Args, FromArgMatches};
    crate::init_logging();
    let command = NodeCommand::<N::Args>::augment_args(
        clap::Command::new(binary)
            .version(crate::VERSION)
            .about(N::ABOUT),
    );
    let command = match NodeCommand::<N::Args>::from_arg_matches(&command.get_matches()) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    crate::block_on_main(run::<N>(command))
}

#[cfg(test)]
mod tests {
    use super::*;
    use gait_schemas::topics;
    use gait_schemas::v1::GaitEvent;
    use prost::Message;

    #[test]
    fn the_outbox_numbers_each_topic_and_refuses_undeclared_ones() {
        let outputs = [
            (topics::EVENTS.stream(), topics::EVENTS.schema()),
            (topics::TURNS.stream(), topics::TURNS.schema()),
        ];
        let mut out = Outbox::new("lb01", &outputs);
        for _ in 0..3 {
            out.send(topics::EVENTS, GaitEvent::default()).unwrap();
        }
        out.send(topics::TURNS, Default::default()).unwrap();
        assert!(out.send(topics::STEPS, Default::default()).is_err());
        let sent: Vec<(usize, u64, String)> = out
            .take()
            .map(|(i, bytes)| {
                let h = gait_schemas::v1::HeaderOnly::decode(bytes.as_slice())
                    .unwrap()
                    .header
                    .unwrap();
                (i, h.seq, h.device_id)
            })
            .collect();
        let lb = || "lb01".to_owned();
        assert_eq!(
            sent,
            [(0, 0, lb()), (0, 1, lb()), (0, 2, lb()), (1, 0, lb())]
        );
    }
}
