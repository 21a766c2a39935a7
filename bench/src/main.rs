//! `gait-bench`: throughput and latency of the bus and the recorder on loopback.
//!
//! Everything runs in this process but over real TCP on 127.0.0.1: an embedded router, a
//! publisher client, and either the recorder (the same code as the node, its own session) or,
//! as the peer in the same run, a bare Zenoh subscriber that only counts.
//!
//!     cargo run --release -p gait-bench -- [--messages 200000] [--latency-seconds 10]
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use clap::Parser;
use gait_io::Compression;
use gait_recorder::RecordArgs;
use gait_runtime::{BusArgs, Node, Role, bus_config};
use gait_schemas::Stamped;
use gait_schemas::time::timestamp_from_ns;
use gait_schemas::v1::ImuRaw;
use prost::Message;
use zenoh::qos::CongestionControl;

#[derive(Parser)]
#[command(about = "Bus and recorder benchmarks on loopback")]
struct Cli {
    /// Messages of the throughput runs
    #[arg(long, default_value_t = 200_000)]
    messages: u64,
    /// Seconds of the 238 Hz latency run
    #[arg(long, default_value_t = 10.0)]
    latency_seconds: f64,
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Realistic ImuRaw messages: the bundled lab walk in LSM9DS1 counts (±8 g, ±500 dps), with
/// every field a serial bridge fills in, so compression figures are those of real data.
fn walk_messages() -> anyhow::Result<Vec<ImuRaw>> {
    let csv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../recordings/lab-walk.imu.csv");
    let file = std::fs::File::open(&csv).with_context(|| csv.display().to_string())?;
    let acc_lsb = 0.000244 * 9.80665;
    let gyr_lsb = 0.0175f64.to_radians();
    let mut out = Vec::new();
    for (i, s) in gait_io::CsvReader::new(file)?.enumerate() {
        let s = s?;
        let c = |v: f64, lsb: f64| (v / lsb).round().clamp(-32768.0, 32767.0) as i32;
        out.push(ImuRaw {
            device_counter: i as u32,
            device_counter_unwrapped: i as u64,
            device_time_us: (i as u64 * 1_000_000) / 238,
            host_receive_time: Some(timestamp_from_ns(now_ns())),
            acc_x: c(s.acc_mps2[0], acc_lsb),
            acc_y: c(s.acc_mps2[1], acc_lsb),
            acc_z: c(s.acc_mps2[2], acc_lsb),
            gyr_x: c(s.gyr_radps[0], gyr_lsb),
            gyr_y: c(s.gyr_radps[1], gyr_lsb),
            gyr_z: c(s.gyr_radps[2], gyr_lsb),
            acc_range_g: 8.0,
            gyr_range_dps: 500.0,
            odr_hz: 238.0,
            acc_mps2_per_count: acc_lsb,
            gyr_radps_per_count: gyr_lsb,
            ..Default::default()
        });
    }
    Ok(out)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router_args = BusArgs {
        listen: vec![endpoint.clone()],
        ..Default::default()
    };
    let router = zenoh::open(bus_config(&router_args, Role::Router)?)
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let bus = BusArgs {
        connect: vec![endpoint],
        ..Default::default()
    };
    let walk = walk_messages()?;
    let sample_size = walk[100].encoded_len() + 16;
    println!(
        "gait-bench: {} messages per throughput run, ImuRaw ≈ {sample_size} B",
        cli.messages
    );

    // Peer: a bare Zenoh subscriber on the same router (no decoding, no file).
    let raw_rate = {
        let sub_session = zenoh::open(bus_config(&bus, Role::Client)?)
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let count = Arc::new(AtomicU64::new(0));
        let first_last = Arc::new(std::sync::Mutex::new((None::<Instant>, None::<Instant>)));
        let (c, fl) = (count.clone(), first_last.clone());
        let _sub = sub_session
            .declare_subscriber("gait/bench/imu/raw")
            .callback(move |_s| {
                let now = Instant::now();
                c.fetch_add(1, Ordering::Relaxed);
                if let Ok(mut g) = fl.lock() {
                    g.0.get_or_insert(now);
                    g.1 = Some(now);
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let pub_session = zenoh::open(bus_config(&bus, Role::Client)?)
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let publisher = pub_session
            .declare_publisher("gait/bench/imu/raw")
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        while !publisher
            .matching_status()
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .matching()
        {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        for i in 0..cli.messages {
            let mut m = walk[i as usize % walk.len()].clone();
            m.header_mut().seq = i;
            publisher
                .put(m.encode_to_vec())
                .await
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        let deadline = Instant::now() + Duration::from_secs(60);
        while count.load(Ordering::Relaxed) < cli.messages && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        let (first, last) = *first_last.lock().map_err(|_| anyhow::anyhow!("lock"))?;
        let received = count.load(Ordering::Relaxed);
        let secs = match (first, last) {
            (Some(f), Some(l)) => (l - f).as_secs_f64().max(1e-9),
            _ => f64::NAN,
        };
        let rate = received as f64 / secs;
        println!("peer   bare zenoh subscriber: {received} received, {rate:.0} msg/s");
        let _ = pub_session.close().await;
        let _ = sub_session.close().await;
        rate
    };

    // The recorder node's code, with its own session, writing a zstd MCAP.
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("bench.mcap");
    let record = RecordArgs {
        bus: bus.clone(),
        output: file.clone(),
        topics: vec!["gait/bench/imu/raw".into()],
        device: "bench".into(),
        name: "recorder".into(),
        compression: Compression::Zstd,
        flush_interval_ms: 500,
        session: None,
        meta: vec![],
        unit_meta: vec![],
        launch_file: None,
        max_messages: Some(cli.messages),
        overwrite: true,
        wiring: false,
    };
    let recorder = tokio::spawn(gait_recorder::run(record));
    let node = Node::open("bench-pub", "bench", &bus).await?;
    let mut publisher = node
        .publisher::<ImuRaw>(gait_schemas::topics::IMU_RAW)
        .await?;
    while !publisher.has_subscribers().await? {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let started = Instant::now();
    for i in 0..cli.messages {
        let mut m = walk[i as usize % walk.len()].clone();
        publisher.put(&mut m).await?;
    }
    let outcome = recorder.await??;
    let total = started.elapsed().as_secs_f64();
    let bytes = std::fs::read(&outcome.path)?;
    let summary = mcap::Summary::read(&bytes)?.context("summary")?;
    let stats = summary.stats.context("statistics")?;
    let span_s = (stats.message_end_time - stats.message_start_time) as f64 * 1e-9;
    let recorded = stats.message_count;
    let rate = recorded as f64 / span_s.max(1e-9);
    let file_mb = bytes.len() as f64 / 1e6;
    let payload_mb = recorded as f64 * walk[100].encoded_len() as f64 / 1e6;
    println!(
        "gait   publisher -> router -> recorder: {recorded}/{} recorded, {rate:.0} msg/s received ({:.2} of the bare peer), {total:.2} s until the file was finished",
        cli.messages,
        rate / raw_rate
    );
    println!(
        "       recorder writes {:.2} MB/s of file ({:.2} MB/s of payload); {:.1} B per message on disk (zstd)",
        file_mb / span_s,
        payload_mb / span_s,
        bytes.len() as f64 / recorded as f64
    );
    let per_hour = bytes.len() as f64 / recorded as f64 * 238.0 * 3600.0 / 1e6;
    println!("       file size per recorded hour at 238 Hz (ImuRaw only): {per_hour:.1} MB");
    let _ = node.close().await;

    // Latency at 238 Hz: publisher stamps, a subscriber compares with its clock (same host).
    let sub_node = Node::open("bench-sub", "bench", &bus).await?;
    let mut inbox = sub_node.inbox::<ImuRaw>("gait/bench/imu/raw").await?;
    let pub_node = Node::open("bench-pub", "bench", &bus).await?;
    let mut publisher = pub_node
        .publisher::<ImuRaw>(gait_schemas::topics::IMU_RAW)
        .await?;
    while !publisher.has_subscribers().await? {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let n = (cli.latency_seconds * 238.0) as usize;
    let receiver = tokio::spawn(async move {
        let mut latencies = Vec::with_capacity(n);
        while latencies.len() < n {
            let Some(r) = inbox.recv().await else { break };
            if let Some(stamp) = r.message.stamp_ns() {
                latencies.push((now_ns().saturating_sub(stamp)) as f64 * 1e-3);
            }
        }
        latencies
    });
    let mut ticker = tokio::time::interval(Duration::from_nanos(1_000_000_000 / 238));
    for i in 0..n {
        ticker.tick().await;
        let mut m = walk[i % walk.len()].clone();
        m.header_mut().stamp = Some(timestamp_from_ns(now_ns()));
        publisher.put(&mut m).await?;
    }
    let mut latencies = tokio::time::timeout(Duration::from_secs(10), receiver).await??;
    latencies.sort_by(f64::total_cmp);
    println!(
        "latency 238 Hz through the router: {} samples, p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        latencies.len(),
        percentile(&latencies, 0.5),
        percentile(&latencies, 0.99),
        latencies.last().copied().unwrap_or(f64::NAN)
    );
    let _ = pub_node.close().await;
    let _ = sub_node.close().await;
    let _ = router.close().await;
    Ok(())
}
