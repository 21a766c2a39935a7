//! A simulated sensor unit (`gait sim`): behaves like the firmware of `firmware/PROTOCOL.md`
//! on a pseudo-terminal or TCP — answers the commands, streams frames at the configured rate
//! (with a clock error in ppm, as a real crystal has), from a signal source with known truth,
//! through a Bluetooth-like link with bursts, stalls, corrupted and dropped bytes and
//! disconnects. It writes the truth beside the stream.
pub mod link;
pub mod source;

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use gait_sensor_protocol::legacy::{self, LegacySample};
use gait_sensor_protocol::{
    CMD_INFO, CMD_START, CMD_STOP, DeviceInfo, Frame, MAX_FRAME, Sample, encode, lsm9ds1,
};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use link::{Endpoint, Link};
use source::Source;

/// Options of `gait sim`.
#[derive(clap::Args, Debug, Clone)]
pub struct SimArgs {
    /// Serve on a pseudo-terminal reachable at this path (a symlink, like /dev/rfcomm0)
    #[arg(long, conflicts_with = "tcp", required_unless_present = "tcp")]
    pub pty: Option<PathBuf>,
    /// Serve on TCP, e.g. 127.0.0.1:7600
    #[arg(long)]
    pub tcp: Option<String>,
    /// Signal: still, walk, calibration (a move-and-hold session with known sensor errors), or csv:FILE (an IMU CSV, resampled and looped)
    #[arg(long, default_value = "walk")]
    pub source: String,
    /// Stop after this many seconds (default: until Ctrl-C)
    #[arg(long)]
    pub duration: Option<f64>,
    /// Write the truth (sample clock, losses, signal truth) to this JSON file on exit
    #[arg(long)]
    pub truth: Option<PathBuf>,
    #[arg(long, default_value_t = 238.0)]
    pub odr_hz: f64,
    /// Clock error of the device's time base, parts per million (+ = fast)
    #[arg(long, default_value_t = 40.0)]
    pub clock_ppm: f64,
    #[arg(long, default_value_t = 8)]
    pub acc_range_g: u8,
    #[arg(long, default_value_t = 500)]
    pub gyr_range_dps: u16,
    /// Send magnetometer values (at 80 Hz) in the frames
    #[arg(long)]
    pub mag: bool,
    /// Speak the thesis's legacy format instead (no counter, no CRC)
    #[arg(long)]
    pub legacy: bool,
    /// Probability that a byte is corrupted on the link
    #[arg(long, default_value_t = 0.0)]
    pub corrupt: f64,
    /// Probability that a byte is lost on the link
    #[arg(long, default_value_t = 0.0)]
    pub drop: f64,
    /// Bluetooth bursts: bytes are delivered every 10..MS milliseconds (0 = at once)
    #[arg(long, default_value_t = 40)]
    pub burst_ms: u64,
    /// Stall the link every S seconds (bytes are held, then delivered late)
    #[arg(long)]
    pub stall_every: Option<f64>,
    #[arg(long, default_value_t = 300)]
    pub stall_ms: u64,
    /// Disconnect the link every S seconds (samples meanwhile are lost)
    #[arg(long)]
    pub disconnect_every: Option<f64>,
    #[arg(long, default_value_t = 1500)]
    pub disconnect_ms: u64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: nix::libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

fn source(spec: &str, seed: u64, fs: f64) -> anyhow::Result<Box<dyn Source>> {
    Ok(match spec {
        "still" => Box::new(source::Still::new(seed)),
        "calibration" => Box::new(source::Calibration::new(fs, seed)),
        "walk" => Box::new(source::Walk::new(seed)),
        other => match other.strip_prefix("csv:") {
            Some(path) => Box::new(source::CsvSource::open(std::path::Path::new(path))?),
            None => anyhow::bail!(
                "unknown --source `{other}`: use still, walk, calibration or csv:FILE"
            ),
        },
    })
}

/// What happened to the samples, for checking a receiver.
#[derive(Debug, Default, serde::Serialize)]
pub struct Truth {
    /// Unix ns of sample counter 0; sample k was measured at t0 + k / fs_hz.
    pub t0_unix_ns: u64,
    pub fs_hz: f64,
    pub nominal_odr_hz: f64,
    /// Samples the device streamed (counter values first..=last, unwrapped).
    pub first_streamed: Option<u64>,
    pub last_streamed: Option<u64>,
    /// Samples never put on the link (link down, host not connected, link buffer full).
    pub not_sent: Vec<u64>,
    /// Samples sent with a byte corrupted or lost (or whose frame boundary was hit).
    pub damaged: Vec<u64>,
    pub disconnects: u64,
    pub stalls: u64,
    pub bytes_sent: u64,
    pub source: serde_json::Value,
    pub legacy: bool,
}

fn counts(v: [f64; 3], per_count: f64) -> [i16; 3] {
    v.map(|x| {
        (x / per_count)
            .round()
            .clamp(i16::MIN as f64, i16::MAX as f64) as i16
    })
}

/// Runs the simulated unit until `--duration` or Ctrl-C; returns (and writes) the truth.
pub fn run(args: &SimArgs) -> anyhow::Result<Truth> {
    // SAFETY: the handler only stores to an atomic.
    unsafe {
        let handler = nix::sys::signal::SigHandler::Handler(on_signal);
        let _ = nix::sys::signal::signal(nix::sys::signal::Signal::SIGINT, handler);
        let _ = nix::sys::signal::signal(nix::sys::signal::Signal::SIGTERM, handler);
    }
    let acc_lsb =
        lsm9ds1::acc_mps2_per_count(args.acc_range_g).context("--acc-range-g: 2, 4, 8 or 16")?;
    let gyr_lsb = lsm9ds1::gyr_radps_per_count(args.gyr_range_dps)
        .context("--gyr-range-dps: 245, 500 or 2000")?;
    anyhow::ensure!(
        args.odr_hz > 0.0 && args.odr_hz <= 1000.0,
        "--odr-hz must be in (0, 1000]"
    );
    let mut signal = source(
        &args.source,
        args.seed,
        args.odr_hz * (1.0 + args.clock_ppm * 1e-6),
    )?;
    let endpoint = match (&args.pty, &args.tcp) {
        (Some(p), _) => Endpoint::Pty(p.clone()),
        (None, Some(a)) => Endpoint::Tcp(a.clone()),
        _ => anyhow::bail!("give --pty PATH or --tcp ADDR"),
    };
    let mut link = Link::new(endpoint);
    link.up()?;
    eprintln!(
        "simulated sensor unit on {} ({} Hz, source {})",
        link.describe(),
        args.odr_hz,
        args.source
    );
    let info = DeviceInfo::new(
        args.acc_range_g,
        args.gyr_range_dps,
        if args.mag { 8 } else { 0 },
        (args.odr_hz * 10.0).round() as u16,
        800,
        concat!("gait-sim ", env!("CARGO_PKG_VERSION")),
    );
    let mut rng = StdRng::seed_from_u64(args.seed ^ 0x5EED);
    let fs = args.odr_hz * (1.0 + args.clock_ppm * 1e-6);
    let start = Instant::now();
    let t0_unix_ns = SystemTime::now().duration_since(UNIX_EPOCH)?.as_nanos() as u64;
    let mut truth = Truth {
        t0_unix_ns,
        fs_hz: fs,
        nominal_odr_hz: args.odr_hz,
        legacy: args.legacy,
        ..Default::default()
    };
    let mut damaged = BTreeSet::new();
    let mut streaming = false;
    let mut pending: Vec<u8> = Vec::new();
    // Which sample each pending byte belongs to, and whether it ends a frame.
    let mut pending_owner: Vec<u64> = Vec::new();
    let mut next_burst = start;
    let mut stall_until: Option<Instant> = None;
    let mut next_stall = args.stall_every.map(|s| start + Duration::from_secs_f64(s));
    let mut next_disconnect = args
        .disconnect_every
        .map(|s| start + Duration::from_secs_f64(s));
    let mut reconnect_at: Option<Instant> = None;
    let end = args.duration.map(|d| start + Duration::from_secs_f64(d));
    let mut k: u64 = 0;
    let mut frame = [0u8; MAX_FRAME];
    while !STOP.load(Ordering::Relaxed) {
        let due = start + Duration::from_secs_f64(k as f64 / fs);
        if end.is_some_and(|e| due >= e) {
            break;
        }
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let now = Instant::now();
        // Link faults.
        if let Some(at) = next_disconnect.filter(|&at| now >= at) {
            link.down();
            truth.disconnects += 1;
            // What was still waiting for a burst never leaves.
            let mut lost: Vec<u64> = pending_owner
                .iter()
                .copied()
                .filter(|&o| o != u64::MAX)
                .collect();
            lost.dedup();
            truth.not_sent.extend(lost);
            pending.clear();
            pending_owner.clear();
            reconnect_at = Some(at + Duration::from_millis(args.disconnect_ms));
            next_disconnect = args
                .disconnect_every
                .map(|s| at + Duration::from_secs_f64(s));
        }
        if reconnect_at.is_some_and(|at| now >= at) {
            link.up()?;
            reconnect_at = None;
        }
        if let Some(at) = next_stall.filter(|&at| now >= at) {
            stall_until = Some(at + Duration::from_millis(args.stall_ms));
            truth.stalls += 1;
            next_stall = args.stall_every.map(|s| at + Duration::from_secs_f64(s));
        }
        for command in link.poll_commands() {
            match command {
                CMD_START => {
                    streaming = true;
                    if !args.legacy {
                        let n = encode(&Frame::DeviceInfo(info), &mut frame);
                        pending.extend_from_slice(&frame[..n]);
                        pending_owner.extend(std::iter::repeat_n(u64::MAX, n));
                    }
                }
                CMD_STOP => streaming = false,
                CMD_INFO if !args.legacy => {
                    let n = encode(&Frame::DeviceInfo(info), &mut frame);
                    pending.extend_from_slice(&frame[..n]);
                    pending_owner.extend(std::iter::repeat_n(u64::MAX, n));
                }
                _ => {}
            }
        }
        // The sensor samples whether or not anyone listens; the counter always advances.
        let (acc, gyr) = signal.sample(k, k as f64 / fs);
        if streaming {
            truth.first_streamed.get_or_insert(k);
            truth.last_streamed = Some(k);
            let bytes: Vec<u8> = if args.legacy {
                legacy::encode(
                    legacy::DEFAULT_HEADER,
                    &LegacySample {
                        acc: counts(acc, acc_lsb),
                        gyr: counts(gyr, gyr_lsb),
                    },
                )
                .to_vec()
            } else {
                let mag = (args.mag
                    && (k * 80) / args.odr_hz as u64 != ((k + 1) * 80) / args.odr_hz as u64)
                    .then_some([250, -120, 410]);
                let s = Sample {
                    counter: k as u16,
                    acc: counts(acc, acc_lsb),
                    gyr: counts(gyr, gyr_lsb),
                    mag,
                    ..Default::default()
                };
                let n = encode(&Frame::Sample(s), &mut frame);
                frame[..n].to_vec()
            };
            if !link.connected() {
                truth.not_sent.push(k);
            } else {
                let last = bytes.len() - 1;
                for (i, &b) in bytes.iter().enumerate() {
                    if args.drop > 0.0 && rng.random::<f64>() < args.drop {
                        damaged.insert(k);
                        if i == last {
                            damaged.insert(k + 1);
                        }
                        continue;
                    }
                    let b = if args.corrupt > 0.0 && rng.random::<f64>() < args.corrupt {
                        damaged.insert(k);
                        if i == last {
                            damaged.insert(k + 1);
                        }
                        b ^ rng.random_range(1..=255u8)
                    } else {
                        b
                    };
                    pending.push(b);
                    pending_owner.push(k);
                }
            }
        }
        // Bluetooth delivers in bursts, and not at all during a stall.
        let stalled = stall_until.is_some_and(|u| now < u);
        if !stalled && now >= next_burst && !pending.is_empty() {
            let sent = link.write(&pending);
            truth.bytes_sent += sent as u64;
            if sent < pending.len() {
                // Whatever did not fit is lost with the frames it belonged to.
                for &owner in &pending_owner[sent..] {
                    if owner != u64::MAX {
                        damaged.insert(owner);
                        damaged.insert(owner + 1);
                    }
                }
            }
            pending.clear();
            pending_owner.clear();
            let gap = if args.burst_ms > 10 {
                rng.random_range(10..=args.burst_ms)
            } else {
                args.burst_ms
            };
            next_burst = now + Duration::from_millis(gap);
        }
        k += 1;
    }
    // Deliver the last burst, then give the host a moment to read it before the link closes.
    if !pending.is_empty() {
        let sent = link.write(&pending);
        truth.bytes_sent += sent as u64;
        for &owner in &pending_owner[sent..] {
            if owner != u64::MAX {
                damaged.insert(owner);
            }
        }
    }
    std::thread::sleep(Duration::from_millis(200));
    truth.damaged = damaged
        .into_iter()
        .filter(|d| truth.last_streamed.is_some_and(|l| *d <= l))
        .collect();
    truth.not_sent.retain(|k| !truth.damaged.contains(k));
    truth.source = signal.describe();
    if let Some(path) = &args.truth {
        gait_io::files::write_atomically(path, &serde_json::to_vec_pretty(&truth)?)?;
    }
    eprintln!(
        "simulated {} samples ({} not sent, {} damaged), {} disconnects, {} stalls",
        truth
            .last_streamed
            .map_or(0, |l| l + 1 - truth.first_streamed.unwrap_or(0)),
        truth.not_sent.len(),
        truth.damaged.len(),
        truth.disconnects,
        truth.stalls
    );
    Ok(truth)
}
