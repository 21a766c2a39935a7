//! `gait-bench-decoder`: throughput of the sensor-protocol decoder and of the whole bridge core
//! (decode + counter unwrap + clock fit + ImuRaw), with the thesis's host language as the peer:
//! Python decoding the legacy frames (header search + struct.unpack), in the same run.
//!
//!     cargo run --release -p gait-bench --bin gait-bench-decoder -- [--frames 1000000]
use std::time::Instant;

use clap::Parser;
use gait_sensor_protocol::legacy::{self, LegacySample};
use gait_sensor_protocol::{Frame, FrameDecoder, MAX_FRAME, Sample, encode};
use gait_serial_bridge::core::{BridgeCore, Ranges};

#[derive(Parser)]
struct Cli {
    #[arg(long, default_value_t = 1_000_000)]
    frames: usize,
    /// Python interpreter of the peer measurement
    #[arg(long, default_value = "python3")]
    python: String,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let mut stream = Vec::with_capacity(cli.frames * 20);
    let mut legacy_stream = Vec::with_capacity(cli.frames * 16);
    let mut buf = [0u8; MAX_FRAME];
    for i in 0..cli.frames {
        let v = (i as i16).wrapping_mul(31);
        let s = Sample {
            counter: i as u16,
            acc: [v, -v, 4096],
            gyr: [v / 3, 7, -v],
            ..Default::default()
        };
        let n = encode(&Frame::Sample(s), &mut buf);
        stream.extend_from_slice(&buf[..n]);
        legacy_stream.extend(legacy::encode(
            legacy::DEFAULT_HEADER,
            &LegacySample {
                acc: s.acc,
                gyr: s.gyr,
            },
        ));
    }

    let started = Instant::now();
    let mut decoder = FrameDecoder::new();
    let mut frames = 0usize;
    for &b in &stream {
        if let Some(Ok(_)) = decoder.push(b) {
            frames += 1;
        }
    }
    let s = started.elapsed().as_secs_f64();
    println!(
        "frame decoder (COBS + CRC):     {frames} frames in {s:.3} s = {:.2} M frames/s, {:.0} MB/s",
        frames as f64 / s / 1e6,
        stream.len() as f64 / s / 1e6
    );

    let started = Instant::now();
    let mut core = BridgeCore::new("lb01", Ranges::default(), None);
    let t0 = 1_700_000_000_000_000_000u64;
    let mut published = 0usize;
    for (i, chunk) in stream.chunks(20 * 8).enumerate() {
        let t = t0 + (i as u64 * 8 + 7) * 1_000_000_000 / 238;
        published += core.push(chunk, t).len();
    }
    published += core.flush().len();
    let s = started.elapsed().as_secs_f64();
    let rate = published as f64 / s;
    println!(
        "bridge core (decode+clock+msg): {published} samples in {s:.3} s = {:.2} M samples/s ({:.0}x the 238 Hz stream)",
        rate / 1e6,
        rate / 238.0
    );

    let started = Instant::now();
    let mut legacy_decoder = legacy::LegacyDecoder::new(legacy::DEFAULT_HEADER);
    let legacy_frames = legacy_stream
        .iter()
        .filter_map(|&b| legacy_decoder.push(b))
        .count();
    let s = started.elapsed().as_secs_f64();
    let ours = legacy_frames as f64 / s;
    println!(
        "legacy decoder (Rust):          {legacy_frames} frames in {s:.3} s = {:.2} M frames/s",
        ours / 1e6
    );

    let dir = tempfile::tempdir()?;
    let capture = dir.path().join("legacy.bin");
    std::fs::write(&capture, &legacy_stream)?;
    let script = r#"
import struct, sys, time
data = open(sys.argv[1], "rb").read()
header = bytes([0, 255, 0, 255])
t = time.perf_counter()
i = n = 0
unpack = struct.Struct(">6h").unpack_from
while True:
    j = data.find(header, i)
    if j < 0 or j + 16 > len(data):
        break
    unpack(data, j + 4)
    n += 1
    i = j + 16
print(n, time.perf_counter() - t)
"#;
    match std::process::Command::new(&cli.python)
        .args(["-c", script])
        .arg(&capture)
        .output()
    {
        Ok(out) if out.status.success() => {
            let text = String::from_utf8_lossy(&out.stdout);
            let mut parts = text.split_whitespace();
            let n: f64 = parts.next().and_then(|x| x.parse().ok()).unwrap_or(0.0);
            let secs: f64 = parts
                .next()
                .and_then(|x| x.parse().ok())
                .unwrap_or(f64::NAN);
            let peer = n / secs;
            println!(
                "peer: Python legacy decoding:   {n} frames in {secs:.3} s = {:.2} M frames/s; Rust/Python = {:.1}",
                peer / 1e6,
                ours / peer
            );
        }
        _ => println!("peer: Python not available ({}), skipped", cli.python),
    }
    Ok(())
}
