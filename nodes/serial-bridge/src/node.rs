//! The serial-bridge node: link I/O around [`BridgeCore`]. It opens the port (or TCP
//! endpoint), asks for the device info, starts the stream, publishes what the core gives, and
//! reopens the link by itself whenever it fails or disappears.
use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use gait_runtime::{BusArgs, Node};
use gait_schemas::v1::{DeviceInfo, ImuRaw, StatusLevel};
use gait_sensor_protocol::{CMD_INFO, CMD_START, CMD_STOP};
use tokio::sync::mpsc;

use crate::core::{BridgeCore, Output, Ranges};

/// Options of `gait-serial-bridge` / `gait bridge`.
#[derive(clap::Args, Debug, Clone)]
pub struct BridgeArgs {
    /// Serial device (/dev/rfcomm0, /dev/ttyUSB0, a pseudo-terminal ...) or tcp://HOST:PORT
    #[arg(long)]
    pub port: String,
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Decode the thesis's legacy frames (4-byte header + 12 bytes, no counter, no CRC)
    #[arg(long)]
    pub legacy: bool,
    /// Legacy header, 8 hex digits
    #[arg(long, default_value = "00ff00ff", value_parser = parse_header)]
    pub legacy_header: [u8; 4],
    /// Accelerometer range (g) assumed until the device reports its own
    #[arg(long, default_value_t = 8)]
    pub acc_range_g: u8,
    /// Gyroscope range (dps) assumed until the device reports its own
    #[arg(long, default_value_t = 500)]
    pub gyr_range_dps: u16,
    /// Sample rate (Hz) assumed until the device reports its own
    #[arg(long, default_value_t = crate::core::THESIS_ODR_HZ)]
    pub odr_hz: f64,
    /// Longest wait between two attempts to reopen the link, seconds
    #[arg(long, default_value_t = 2.0)]
    pub max_retry_s: f64,
    #[arg(long, env = "GAIT_DEVICE", default_value = "lb01")]
    pub device: String,
    #[arg(long, env = "GAIT_NODE_NAME", default_value = "serial-bridge")]
    pub name: String,
    /// Check the options, print what the node reads and writes (JSON) and exit
    #[arg(long, hide = true)]
    pub wiring: bool,
    #[command(flatten)]
    pub bus: BusArgs,
}

fn parse_header(s: &str) -> Result<[u8; 4], String> {
    let bytes: Vec<u8> = (0..s.len())
        .step_by(2)
        .map(|i| s.get(i..i + 2).and_then(|h| u8::from_str_radix(h, 16).ok()))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("`{s}` is not hex"))?;
    bytes
        .try_into()
        .map_err(|_| format!("`{s}`: a header is 4 bytes (8 hex digits)"))
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

enum LinkEvent {
    Bytes(Vec<u8>, u64),
    Closed(String),
}

trait Link: Read + Write + Send {}
impl<T: Read + Write + Send> Link for T {}

/// Opens the link; the returned writer is for commands, the reader goes to a thread.
fn open(port: &str, baud: u32) -> anyhow::Result<(Box<dyn Link>, Box<dyn Link>)> {
    if let Some(addr) = port.strip_prefix("tcp://") {
        let stream =
            std::net::TcpStream::connect(addr).with_context(|| format!("connecting to {addr}"))?;
        stream.set_read_timeout(Some(Duration::from_millis(100)))?;
        stream.set_nodelay(true)?;
        let writer = stream.try_clone()?;
        return Ok((Box::new(stream), Box::new(writer)));
    }
    let path = PathBuf::from(port);
    let serial = serialport::new(port, baud)
        .timeout(Duration::from_millis(100))
        .open_native()
        .with_context(|| format!("opening {}", path.display()))?;
    let writer = serial.try_clone_native()?;
    Ok((Box::new(serial), Box::new(writer)))
}

fn spawn_reader(
    mut link: Box<dyn Link>,
    tx: mpsc::UnboundedSender<LinkEvent>,
    stop: Arc<AtomicBool>,
) {
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while !stop.load(Ordering::Relaxed) {
            match link.read(&mut buf) {
                Ok(0) => {
                    let _ = tx.send(LinkEvent::Closed("end of stream".into()));
                    return;
                }
                Ok(n) => {
                    if tx
                        .send(LinkEvent::Bytes(buf[..n].to_vec(), now_ns()))
                        .is_err()
                    {
                        return;
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => {
                    let _ = tx.send(LinkEvent::Closed(e.to_string()));
                    return;
                }
            }
        }
    });
}

/// Runs the bridge until SIGINT/SIGTERM.
pub async fn run(args: BridgeArgs) -> anyhow::Result<()> {
    if args.wiring {
        use gait_schemas::topics::{DEVICE, IMU_RAW};
        gait_runtime::keys::check_device_id(&args.device)?;
        gait_runtime::print_wiring(
            "serial-bridge",
            &[],
            &[
                (IMU_RAW.key(&args.device), IMU_RAW.schema()),
                (DEVICE.key(&args.device), DEVICE.schema()),
            ],
        );
        return Ok(());
    }
    let node = Node::open(&args.name, &args.device, &args.bus).await?;
    let mut imu = node
        .publisher::<ImuRaw>(gait_schemas::topics::IMU_RAW)
        .await?;
    let mut info_pub = node
        .publisher::<DeviceInfo>(gait_schemas::topics::DEVICE)
        .await?;
    let _status = node.start_status().await?;
    let counters = node.counters.clone();
    let ranges = Ranges {
        acc_range_g: args.acc_range_g,
        gyr_range_dps: args.gyr_range_dps,
        mag_range_gauss: 8,
        odr_hz: args.odr_hz,
    };
    let mut core = BridgeCore::new(
        &args.device,
        ranges,
        args.legacy.then_some(args.legacy_header),
    );
    let mut last_info: Option<DeviceInfo> = None;
    let shutdown = gait_runtime::shutdown_signal();
    tokio::pin!(shutdown);
    let mut retry = Duration::from_millis(100);
    let mut warned = false;
    let mut reconnects = 0u64;
    'links: loop {
        let (reader, mut writer) = match open(&args.port, args.baud) {
            Ok(link) => link,
            Err(e) => {
                if !warned {
                    tracing::warn!("device not available ({e:#}); retrying until it is");
                    counters.report(StatusLevel::Warn, format!("waiting for {}", args.port));
                    warned = true;
                }
                tokio::select! {
                    _ = &mut shutdown => break 'links,
                    _ = tokio::time::sleep(retry) => {}
                }
                retry = (retry * 2).min(Duration::from_secs_f64(args.max_retry_s.max(0.1)));
                continue;
            }
        };
        warned = false;
        retry = Duration::from_millis(100);
        let commands: &[u8] = if args.legacy {
            &[CMD_START]
        } else {
            &[CMD_INFO, CMD_START]
        };
        if let Err(e) = writer.write_all(commands).and_then(|_| writer.flush()) {
            tracing::warn!("cannot send the start command: {e}");
            continue;
        }
        tracing::info!("streaming from {}", args.port);
        counters.report(StatusLevel::Ok, format!("streaming from {}", args.port));
        let (tx, mut rx) = mpsc::unbounded_channel();
        let stop = Arc::new(AtomicBool::new(false));
        spawn_reader(reader, tx, stop.clone());
        let mut info_tick = tokio::time::interval(Duration::from_secs(5));
        let closed = loop {
            tokio::select! {
                _ = &mut shutdown => {
                    let _ = writer.write_all(&[CMD_STOP]);
                    stop.store(true, Ordering::Relaxed);
                    break 'links;
                }
                _ = info_tick.tick() => {
                    // Repeated so that late joiners (a viewer, a recorder restarted) learn the ranges.
                    if let Some(info) = &last_info {
                        let mut info = info.clone();
                        info_pub.put(&mut info).await?;
                    }
                    update_counters(&counters, &core, reconnects);
                }
                event = rx.recv() => match event {
                    Some(LinkEvent::Bytes(bytes, t)) => {
                        counters.count("bytes", bytes.len() as f64);
                        for output in core.push(&bytes, t) {
                            publish(output, &mut imu, &mut info_pub, &mut last_info).await?;
                        }
                    }
                    Some(LinkEvent::Closed(why)) => break why,
                    None => break "reader stopped".to_owned(),
                }
            }
        };
        stop.store(true, Ordering::Relaxed);
        core.link_lost();
        reconnects += 1;
        update_counters(&counters, &core, reconnects);
        tracing::warn!("link to {} lost ({closed}); reopening", args.port);
        counters.report(StatusLevel::Warn, format!("link lost: {closed}"));
    }
    for output in core.flush() {
        publish(output, &mut imu, &mut info_pub, &mut last_info).await?;
    }
    update_counters(&counters, &core, reconnects);
    let s = core.stats;
    let d = core.decoder_stats();
    tracing::info!(
        "{} samples published, {} lost, {} CRC errors, {} reconnects",
        s.samples,
        s.lost_samples,
        d.crc_errors,
        reconnects
    );
    // Let the last samples leave before the session closes.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = node.close().await;
    Ok(())
}

async fn publish(
    output: Output,
    imu: &mut gait_runtime::Publisher<ImuRaw>,
    info_pub: &mut gait_runtime::Publisher<DeviceInfo>,
    last_info: &mut Option<DeviceInfo>,
) -> anyhow::Result<()> {
    match output {
        Output::Imu(mut m) => imu.put(&mut m).await?,
        Output::DeviceInfo(mut info) => {
            if info.sensor == crate::core::SENSOR_NONE {
                tracing::warn!(
                    "the device reports that its sensor does not answer (wiring, power); it keeps trying"
                );
            }
            info_pub.put(&mut info).await?;
            *last_info = Some(info);
        }
    }
    Ok(())
}

fn update_counters(counters: &gait_runtime::Counters, core: &BridgeCore, reconnects: u64) {
    let s = core.stats;
    let d = core.decoder_stats();
    counters.set("samples", s.samples as f64);
    counters.set("lost_samples", s.lost_samples as f64);
    counters.set("crc_errors", d.crc_errors as f64);
    counters.set("frames_dropped", d.dropped() as f64);
    counters.set("frames", d.frames as f64);
    counters.set("device_resets", s.device_resets as f64);
    counters.set("rejected_samples", s.rejected_samples as f64);
    counters.set("legacy_resyncs", s.legacy_resyncs as f64);
    counters.set("reconnects", reconnects as f64);
    counters.set("clock_drift_ppm", core.drift_ppm());
    counters
        .sequence_gaps
        .store(s.lost_samples, Ordering::Relaxed);
}
