//! The sensor unit's firmware: its protocol encoder compiled natively against the shared test
//! vectors, and the real firmware image (avr-gcc, ATmega328P) run in simavr with a simulated
//! LSM9DS1 and its UART on a pseudo-terminal, read by the serial bridge for 60+ simulated
//! seconds: every sample must arrive, with the simulated sensor's values, its counter, at 238 Hz.
//!
//! The simavr test needs Debian's gcc-avr, avr-libc and libsimavr-dev; without them it prints
//! SKIPPED, unless GAIT_REQUIRE_FIRMWARE or GAIT_REQUIRE_ALL is set (CI sets them), then it fails.
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use gait_e2e::*;
use gait_schemas::Stamped;
use gait_schemas::v1::{ImuFlag, ImuRaw, NodeStatus};

const ODR_HZ: f64 = 238.0;

fn make(build: &Path, targets: &[&str]) {
    let out = Command::new("make")
        .arg("-C")
        .arg(repo().join("firmware"))
        .arg(format!("BUILD={}", build.display()))
        .args(targets)
        .output()
        .expect("running make");
    assert!(
        out.status.success(),
        "make {targets:?} failed:\n{}",
        text(&out)
    );
    eprintln!("{}", text(&out));
}

#[test]
fn firmware_encoder_matches_the_shared_vectors() {
    let build = tempfile::tempdir().unwrap();
    make(build.path(), &["check"]);
}

fn toolchain_present() -> bool {
    let avr_gcc = Command::new("avr-gcc")
        .arg("--version")
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    let simavr = Path::new("/usr/include/simavr/sim_avr.h").is_file();
    if avr_gcc && simavr {
        return true;
    }
    assert!(
        std::env::var_os("GAIT_REQUIRE_FIRMWARE").is_none(),
        "GAIT_REQUIRE_FIRMWARE is set but avr-gcc ({avr_gcc}) or libsimavr-dev ({simavr}) is missing"
    );
    skipped("the firmware image test: install gcc-avr avr-libc libsimavr-dev (CI does)");
    false
}

/// Rows of a CSV of integers and floats written by the harness, keyed by its first column.
fn read_truth(path: &Path) -> BTreeMap<u64, Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[0] as u64, v)
        })
        .collect()
}

struct BridgedRun {
    summary: serde_json::Value,
    ag: BTreeMap<u64, Vec<f64>>,
    mag: BTreeMap<u64, Vec<f64>>,
    imu: Vec<ImuRaw>,
    status: NodeStatus,
    /// What the launched nodes printed.
    log: String,
    /// `make size`'s line: flash and RAM use of the image.
    size: String,
}

/// Builds the image and the harness and runs them with the bridge (`None`: no toolchain).
fn simulate(sim_args: &[&str]) -> Option<BridgedRun> {
    if !toolchain_present() {
        return None;
    }
    let build = tempfile::tempdir().unwrap();
    make(build.path(), &["all", "sim"]);
    let dir = tempfile::tempdir().unwrap();
    let mut run = run_with_bridge(build.path(), dir.path(), sim_args);
    run.size = std::fs::read_to_string(build.path().join("size.txt")).unwrap();
    Some(run)
}

/// The firmware image in `lsm9ds1-sim` (paced to the wall clock) with the serial bridge and the
/// recorder on its pseudo-terminal; the bridge starts the stream about 1 s in.
fn run_with_bridge(build: &Path, dir: &Path, sim_args: &[&str]) -> BridgedRun {
    let tty = dir.join("tty");
    let summary_path = dir.join("summary.json");
    let recording = dir.join("firmware.mcap");
    let sim = Command::new(build.join("lsm9ds1-sim"))
        .arg(build.join("gait-fw.elf"))
        .arg("--pty")
        .arg(&tty)
        .args(sim_args)
        .arg("--truth-dir")
        .arg(dir)
        .arg("--summary")
        .arg(&summary_path)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    for _ in 0..100 {
        if tty.exists() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let launch = bridge_launch(dir, &tty, &recording, "");
    let launcher = start_launch(&launch);
    let sim_out = sim.wait_with_output().unwrap();
    assert!(
        sim_out.status.success(),
        "lsm9ds1-sim: {}",
        String::from_utf8_lossy(&sim_out.stderr)
    );
    std::thread::sleep(Duration::from_secs(1));
    let log = text(&stop_launch(launcher));

    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&summary_path).unwrap()).unwrap();
    eprintln!("{summary:#}");
    let (imu, status) = bridged_samples(&recording);
    BridgedRun {
        summary,
        ag: read_truth(&dir.join("ag.csv")),
        mag: read_truth(&dir.join("mag.csv")),
        imu,
        status,
        log,
        size: String::new(),
    }
}

#[test]
fn firmware_image_in_simavr_streams_every_sample_to_the_serial_bridge() {
    let Some(run) = simulate(&["--duration", "64"]) else {
        return;
    };
    // "gait-fw: flash F of 32768 bytes (..), RAM R of 2048 bytes (..) before the stack"
    let numbers: Vec<u64> = run
        .size
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .collect();
    let (flash, ram) = (numbers[0], numbers[4]);
    assert!(flash > 1000 && flash < 32768 - 512, "{}", run.size); // 512 bytes: Optiboot
    assert!(ram > 0 && ram < 1024, "{}", run.size); // half of the RAM left to the stack
    let s = &run.summary;

    // What the firmware configured and how it behaved, as the simulated sensor saw it.
    let reg = |k: &str| s[k].as_u64().unwrap();
    assert_eq!(s["crashed"], false);
    assert_eq!(
        reg("ctrl_reg1_g"),
        0x89,
        "238 Hz, ±500 dps, 29 Hz bandwidth"
    );
    assert_eq!(reg("ctrl_reg2_g"), 0x02, "output after LPF2");
    assert_eq!(reg("ctrl_reg6_xl"), 0x98, "238 Hz, ±8 g");
    assert_eq!(
        reg("ctrl_reg7_xl"),
        0xC0,
        "digital low-pass at ODR/9 = 26.4 Hz"
    );
    assert_eq!(
        reg("ctrl_reg8") & 0x64,
        0x64,
        "BDU, active-low interrupts, auto-increment"
    );
    assert_eq!((reg("int1_ctrl"), reg("int2_ctrl")), (0x01, 0x02));
    assert_eq!(s["ag_odr_hz"].as_f64(), Some(ODR_HZ));
    assert_eq!(s["mag_odr_hz"].as_f64(), Some(80.0));
    for zero in [
        "ag_samples_overwritten_unread",
        "mag_samples_overwritten_unread",
        "writes_to_read_only_registers",
        "reads_of_reserved_registers",
        "nacked_addresses",
        "pty_bytes_dropped",
        "other_frames",
    ] {
        assert_eq!(reg(zero), 0, "{zero}");
    }
    let period_us = 1e6 / ODR_HZ;
    let mean_latency = s["drdy_to_frame_end_mean_us"].as_f64().unwrap();
    assert!(
        mean_latency < period_us,
        "a frame takes {mean_latency:.0} us on average from data-ready to its last byte"
    );

    let (ag, mag, imu, status) = (&run.ag, &run.mag, &run.imu, &run.status);
    assert!(!imu.is_empty(), "the serial bridge published nothing");

    // Counter: consecutive, nothing lost, nothing twice, 60+ simulated seconds.
    let first = imu[0].device_counter_unwrapped;
    for (k, m) in imu.iter().enumerate() {
        assert_eq!(
            m.device_counter_unwrapped,
            first + k as u64,
            "sample {k}: counter {} (a gap or a repeat)",
            m.device_counter_unwrapped
        );
        assert_eq!(m.flags & ImuFlag::GapBefore as u32, 0, "gap flagged at {k}");
    }
    let seconds = imu.len() as f64 / ODR_HZ;
    assert!(seconds >= 60.0, "only {seconds:.1} s of samples streamed");
    assert_eq!(
        imu.len() as u64,
        reg("sample_frames"),
        "frames the UART sent vs published"
    );
    assert_eq!(status.counters.get("lost_samples").copied(), Some(0.0));
    assert_eq!(
        status.counters.get("crc_errors").copied().unwrap_or(0.0),
        0.0
    );

    // Values: each sample holds what the simulated sensor's registers held at that index.
    let mut temperatures = 0;
    let mut mag_seen = Vec::new();
    for m in imu {
        let t = ag
            .get(&m.device_counter_unwrapped)
            .unwrap_or_else(|| panic!("no sensor sample {}", m.device_counter_unwrapped));
        let got = [m.acc_x, m.acc_y, m.acc_z, m.gyr_x, m.gyr_y, m.gyr_z];
        let want: Vec<i32> = t[2..8].iter().map(|&v| v as i32).collect();
        assert_eq!(
            got.as_slice(),
            want.as_slice(),
            "sample {}",
            m.device_counter_unwrapped
        );
        if m.has_temperature {
            temperatures += 1;
            assert_eq!(
                m.temperature, t[8] as i32,
                "temperature of {}",
                m.device_counter_unwrapped
            );
        }
        if m.has_mag {
            mag_seen.push([m.mag_x, m.mag_y, m.mag_z]);
        }
        assert_eq!(m.odr_hz, ODR_HZ as f32);
        assert_eq!((m.acc_range_g, m.gyr_range_dps), (8.0, 500.0));
    }
    assert!(
        (seconds - temperatures as f64).abs() <= 1.0,
        "temperature once per second"
    );
    // Magnetometer: every 80 Hz sample once, in order, none skipped.
    let start = mag
        .iter()
        .find(|(_, v)| v[2..5].iter().map(|&x| x as i32).eq(mag_seen[0]))
        .map(|(k, _)| *k)
        .expect("the first magnetometer sample is one the sensor made");
    for (k, got) in mag_seen.iter().enumerate() {
        let want: Vec<i32> = mag[&(start + k as u64)][2..5]
            .iter()
            .map(|&v| v as i32)
            .collect();
        assert_eq!(
            got.as_slice(),
            want.as_slice(),
            "magnetometer sample {}",
            start + k as u64
        );
    }
    let mag_rate = mag_seen.len() as f64 / seconds;
    assert!(
        (mag_rate - 80.0).abs() < 1.0,
        "magnetometer at {mag_rate:.1} Hz"
    );

    // Rate: the bridge's sample times (device counter fitted to host time) step at 1/238 s.
    let span_s =
        (imu.last().unwrap().stamp_ns().unwrap() - imu[0].stamp_ns().unwrap()) as f64 / 1e9;
    let rate = (imu.len() - 1) as f64 / span_s;
    eprintln!(
        "{} samples ({seconds:.1} s) in order with the sensor's values; {} magnetometer samples; {temperatures} temperatures; rate {rate:.2} Hz; mean data-ready to end of frame {mean_latency:.0} us",
        imu.len(),
        mag_seen.len()
    );
    assert!((rate - ODR_HZ).abs() < 0.5, "sample rate {rate:.3} Hz");
}

/// Without a magnetometer on the bus the firmware says so (range 0) and streams acc + gyro
/// only; `i`, `s`, `x` and an unknown byte behave as PROTOCOL.md says. Read straight from the
/// pseudo-terminal with the host's decoder.
#[test]
fn firmware_without_magnetometer_and_its_commands() {
    use gait_sensor_protocol::{Frame, FrameDecoder};
    use std::io::{Read, Write};
    if !toolchain_present() {
        return;
    }
    let build = tempfile::tempdir().unwrap();
    make(build.path(), &["sim"]);
    let dir = tempfile::tempdir().unwrap();
    let tty = dir.path().join("tty");
    let mut sim = Command::new(build.path().join("lsm9ds1-sim"))
        .arg(build.path().join("gait-fw.elf"))
        .arg("--pty")
        .arg(&tty)
        .args(["--duration", "8", "--no-mag", "--summary"])
        .arg(dir.path().join("summary.json"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    for _ in 0..100 {
        if tty.exists() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut port = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&tty)
        .unwrap();
    let mut reader = port.try_clone().unwrap();
    let frames = std::thread::spawn(move || {
        let mut decoder = FrameDecoder::new();
        let mut frames = Vec::new();
        let mut buf = [0u8; 4096];
        // Until the simulator ends (the pty reports EIO or end of file).
        while let Ok(n) = reader.read(&mut buf) {
            if n == 0 {
                break;
            }
            for &b in &buf[..n] {
                if let Some(Ok(f)) = decoder.push(b) {
                    frames.push((std::time::Instant::now(), f));
                }
            }
        }
        (frames, decoder.stats)
    });
    std::thread::sleep(Duration::from_millis(300));
    port.write_all(b"?").unwrap(); // ignored
    std::thread::sleep(Duration::from_millis(300));
    port.write_all(b"s").unwrap();
    std::thread::sleep(Duration::from_secs(2));
    port.write_all(b"x").unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let stopped = std::time::Instant::now();
    port.write_all(b"i").unwrap();
    std::thread::sleep(Duration::from_millis(500));
    port.write_all(b"s").unwrap();
    std::thread::sleep(Duration::from_secs(1));
    assert!(sim.wait().unwrap().success());
    drop(port);
    let (frames, stats) = frames.join().unwrap();
    assert_eq!(stats.dropped(), 0, "{stats:?}");

    let infos: Vec<_> = frames
        .iter()
        .filter_map(|(_, f)| match f {
            Frame::DeviceInfo(d) => Some(*d),
            _ => None,
        })
        .collect();
    assert_eq!(infos.len(), 3, "one per `s` and one for `i`");
    for d in &infos {
        assert_eq!((d.sensor, d.mag_range_gauss, d.mag_odr_decihz), (1, 0, 0));
        assert_eq!(
            (d.acc_range_g, d.gyr_range_dps, d.odr_decihz),
            (8, 500, 2380)
        );
        assert_eq!(d.firmware(), b"gait-fw 1.0.0");
    }
    let samples: Vec<_> = frames
        .iter()
        .filter_map(|(t, f)| match f {
            Frame::Sample(s) => Some((*t, *s)),
            _ => None,
        })
        .collect();
    assert!(samples.iter().all(|(_, s)| s.mag.is_none() && !s.overrun));
    // Two streams (2 s, then ~1 s), nothing between `x` and the second `s`; the counter is
    // the device's clock, so it jumps by the samples made while not streaming.
    let split = samples
        .windows(2)
        .position(|w| w[1].1.counter != w[0].1.counter.wrapping_add(1))
        .expect("a second stream after `x`");
    let (a, b) = samples.split_at(split + 1);
    assert!(
        (a.len() as f64 - 2.0 * ODR_HZ).abs() < 48.0, // wall-clock sleeps: ~0.2 s
        "{} samples in 2 s",
        a.len()
    );
    assert!(
        b.len() as f64 > 0.8 * ODR_HZ,
        "{} samples after the second `s`",
        b.len()
    );
    assert!(
        b.windows(2)
            .all(|w| w[1].1.counter == w[0].1.counter.wrapping_add(1))
    );
    let paused = b[0].1.counter.wrapping_sub(a.last().unwrap().1.counter) as f64 / ODR_HZ;
    assert!(
        (paused - 1.0).abs() < 0.2,
        "counter advanced {paused:.2} s while stopped"
    );
    assert!(a.iter().all(|(t, _)| *t < stopped));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["mag_odr_hz"].as_f64(), Some(0.0));
    assert!(
        summary["nacked_addresses"].as_u64().unwrap() > 0,
        "the firmware looked for it"
    );
}

/// The sensor leaves the bus for 2.5 s (a loose connector) and comes back at its power-on
/// defaults: the firmware notices, sets it up again and streams on; the counter keeps device
/// time across the gap (±1 sample), the bridge counts the gap as lost samples, and no sample
/// holds anything but what the sensor measured.
#[test]
fn firmware_sets_the_sensor_up_again_after_a_drop_out() {
    drop_out("10:12.5", 2.5..2.8);
}

/// A brown-out: the sensor resets to its defaults for 1 ms without the bus noticing; its
/// interrupt lines (active high by default, no data) then read as data-ready. The firmware
/// must see from STATUS_REG that there is no data and set the sensor up again.
#[test]
fn firmware_sets_the_sensor_up_again_after_a_brown_out() {
    drop_out("10:10.001", 0.0..0.2);
}

fn drop_out(absent: &str, expected_missing_s: std::ops::Range<f64>) {
    let Some(run) = simulate(&["--duration", "24", "--ag-absent", absent]) else {
        return;
    };
    assert_eq!(run.summary["ag_dropouts"].as_u64(), Some(1));
    assert_eq!(
        run.summary["ctrl_reg1_g"].as_u64(),
        Some(0x89),
        "set up again"
    );
    // The signal's acc_y is (257 n + 11) mod 2^16; 65281 = 257^-1 mod 2^16 recovers n.
    let index = |m: &ImuRaw| ((m.acc_y as i64 - 11).rem_euclid(65536) * 65281) % 65536;
    let mut offsets = Vec::new();
    for m in &run.imu {
        let n = index(m) as u64;
        let t = run.ag.get(&n).unwrap_or_else(|| {
            panic!(
                "counter {}: values the sensor never held",
                m.device_counter_unwrapped
            )
        });
        let got = [m.acc_x, m.acc_y, m.acc_z, m.gyr_x, m.gyr_y, m.gyr_z];
        let want: Vec<i32> = t[2..8].iter().map(|&v| v as i32).collect();
        assert_eq!(
            got.as_slice(),
            want.as_slice(),
            "counter {}",
            m.device_counter_unwrapped
        );
        offsets.push(m.device_counter_unwrapped as i64 - n as i64);
    }
    let gaps: Vec<usize> = run
        .imu
        .windows(2)
        .enumerate()
        .filter(|(_, w)| w[1].device_counter_unwrapped != w[0].device_counter_unwrapped + 1)
        .map(|(k, _)| k + 1)
        .collect();
    assert_eq!(gaps.len(), 1, "one gap, at the drop-out: {gaps:?}");
    let (before, after) = run.imu.split_at(gaps[0]);
    let missing =
        after[0].device_counter_unwrapped - before.last().unwrap().device_counter_unwrapped - 1;
    let missing_s = missing as f64 / ODR_HZ;
    eprintln!(
        "{absent}: {} samples before, {} after; {missing} missing ({missing_s:.3} s)",
        before.len(),
        after.len()
    );
    assert!(
        expected_missing_s.contains(&missing_s),
        "{missing_s:.3} s missing, expected {expected_missing_s:?}"
    );
    assert!(after[0].flags & ImuFlag::GapBefore as u32 != 0);
    assert!(before.len() as f64 > 8.0 * ODR_HZ && after.len() as f64 > 10.0 * ODR_HZ);
    // Device time across the gap: the counter follows the sensor's own sample index.
    let (o1, o2) = (offsets[0], offsets[offsets.len() - 1]);
    assert!(offsets[..gaps[0]].iter().all(|&o| o == o1));
    assert!(offsets[gaps[0]..].iter().all(|&o| o == o2));
    assert!(
        (o2 - o1).abs() <= 1,
        "counter off by {} samples after the gap",
        o2 - o1
    );
    assert_eq!(
        run.status.counters.get("lost_samples").copied(),
        Some(missing as f64)
    );
}

/// The sensor does not answer when the unit starts (not plugged in yet): DEVICE_INFO says
/// sensor 0, the bridge warns, and once the sensor is there the firmware sets it up by itself
/// and streams.
#[test]
fn firmware_waits_for_a_sensor_that_is_not_there_yet() {
    let Some(run) = simulate(&["--duration", "12", "--ag-absent", "0.001:6", "--no-mag"]) else {
        return;
    };
    assert!(
        run.log.contains("its sensor does not answer"),
        "no warning from the bridge:\n{}",
        run.log
    );
    let streamed_s = run.imu.len() as f64 / ODR_HZ;
    assert!(
        (4.0..6.1).contains(&streamed_s),
        "{streamed_s:.2} s streamed"
    );
    assert!(
        run.imu
            .windows(2)
            .all(|w| w[1].device_counter_unwrapped == w[0].device_counter_unwrapped + 1)
    );
    for m in &run.imu {
        let t = &run.ag[&m.device_counter_unwrapped];
        assert_eq!(
            m.acc_y, t[3] as i32,
            "counter {}",
            m.device_counter_unwrapped
        );
    }
}
