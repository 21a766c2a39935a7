//! The Foxglove bridge node: subscribes to the bus (`gait/**` by default) and serves every stream
//! over the Foxglove WebSocket protocol with the Foxglove SDK, one channel per key, with the
//! message's own protobuf schema, so Foxglove's panels (plots, 3D with `tf`, raw messages) show
//! the session live. Listens on 127.0.0.1 only unless `--host` says otherwise (patient data).
pub mod subprotocols;

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use anyhow::Context as _;
use gait_runtime::{BusArgs, Node, schema_of};
use gait_schemas::v1::StatusLevel;

#[derive(clap::Args, Debug, Clone)]
pub struct FoxgloveBridgeArgs {
    /// Address to serve on; anything but loopback exposes the session to the network
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// WebSocket port (Foxglove's default 8765)
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Key expressions to serve
    #[arg(long, default_value = "gait/**", value_delimiter = ',')]
    pub topics: Vec<String>,
    #[arg(long, env = "GAIT_DEVICE", default_value = "lb01")]
    pub device: String,
    #[arg(long, env = "GAIT_NODE_NAME", default_value = "foxglove-bridge")]
    pub name: String,
    /// Check the options, print what the node reads and writes (JSON) and exit
    #[arg(long, hide = true)]
    pub wiring: bool,
    #[command(flatten)]
    pub bus: BusArgs,
}

/// Foxglove channel of a bus key, created on its first message.
fn channel(
    ctx: &Arc<foxglove::Context>,
    key: &str,
    schema: &str,
) -> anyhow::Result<Arc<foxglove::RawChannel>> {
    let descriptors =
        gait_schemas::schema_for(schema).with_context(|| format!("no descriptors for {schema}"))?;
    // The topic is the key itself, as in the recordings, so one layout serves both.
    foxglove::ChannelBuilder::new(key)
        .message_encoding("protobuf")
        .schema(foxglove::Schema::new(schema, "protobuf", descriptors))
        .context(ctx)
        .build_raw()
        .with_context(|| format!("cannot create the Foxglove channel of {key}"))
}

pub async fn run(args: FoxgloveBridgeArgs) -> anyhow::Result<()> {
    if args.wiring {
        gait_runtime::print_wiring("foxglove-bridge", &[], &[]);
        return Ok(());
    }
    if args.host != "127.0.0.1" && args.host != "localhost" && args.host != "::1" {
        tracing::warn!(
            "serving on {}: the session is reachable from the network",
            args.host
        );
    }
    let node = Node::open(&args.name, &args.device, &args.bus).await?;
    let ctx = foxglove::Context::new();
    // The SDK's server on a loopback port of its own; the public port is the front that takes
    // every name of the protocol (see `subprotocols`).
    let listener = tokio::net::TcpListener::bind((args.host.as_str(), args.port))
        .await
        .with_context(|| {
            format!(
                "cannot serve on {}:{} (is the port in use?)",
                args.host, args.port
            )
        })?;
    let public = listener.local_addr()?;
    let server = foxglove::WebSocketServer::new()
        .name("gait-lab")
        .bind("127.0.0.1", 0)
        .context(&ctx)
        .start()
        .await
        .context("cannot start the Foxglove server on a loopback port")?;
    let sdk = std::net::SocketAddr::from(([127, 0, 0, 1], server.port()));
    let front = tokio::spawn(subprotocols::front(listener, sdk));
    tracing::info!(
        "Foxglove WebSocket server on ws://{public} (open it in Foxglove: Open connection → Foxglove WebSocket; subprotocols foxglove.sdk.v1 and foxglove.websocket.v1)"
    );
    gait_runtime::print_line(&format!("foxglove: ws://{public}"));
    let _status = node.start_status().await?;
    let (tx, mut rx) = tokio::sync::mpsc::channel::<zenoh::sample::Sample>(16 * 1024);
    let mut subscribers = Vec::new();
    for topic in &args.topics {
        let subscriber = node
            .session
            .declare_subscriber(topic.clone())
            .await
            .map_err(|e| anyhow::anyhow!("cannot subscribe to {topic}: {e}"))?;
        let tx = tx.clone();
        subscribers.push(tokio::spawn(async move {
            while let Ok(sample) = subscriber.recv_async().await {
                if tx.send(sample).await.is_err() {
                    break;
                }
            }
        }));
    }
    drop(tx);
    let mut channels: HashMap<String, Arc<foxglove::RawChannel>> = HashMap::new();
    let shutdown = gait_runtime::shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        let sample = tokio::select! {
            _ = &mut shutdown => break,
            s = rx.recv() => match s { Some(s) => s, None => break },
        };
        node.counters.messages_in.fetch_add(1, Ordering::Relaxed);
        let key = sample.key_expr().as_str().to_owned();
        let Some(schema) = schema_of(&sample).filter(|s| gait_schemas::is_known(s)) else {
            node.counters.count("skipped_unknown_schema", 1.0);
            continue;
        };
        let ch = match channels.get(&key) {
            Some(c) => c.clone(),
            None => match channel(&ctx, &key, &schema) {
                Ok(c) => {
                    tracing::info!("serving {key} ({schema})");
                    channels.insert(key.clone(), c.clone());
                    node.counters.set("channels", channels.len() as f64);
                    c
                }
                Err(e) => {
                    node.counters.report(StatusLevel::Warn, format!("{e:#}"));
                    continue;
                }
            },
        };
        let log_time = sample.timestamp().and_then(|t| {
            t.get_time()
                .to_system_time()
                .duration_since(std::time::UNIX_EPOCH)
                .ok()
                .map(|d| d.as_nanos() as u64)
        });
        let bytes = sample.payload().to_bytes();
        ch.log_with_meta(&bytes, foxglove::PartialMetadata { log_time });
        node.counters.messages_out.fetch_add(1, Ordering::Relaxed);
    }
    for s in subscribers {
        s.abort();
    }
    front.abort();
    server.stop().wait().await;
    let _ = node.close().await;
    Ok(())
}
