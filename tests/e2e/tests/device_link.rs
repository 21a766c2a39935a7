//! The device link end to end over a pseudo-terminal: the simulated sensor unit (firmware
//! protocol, 238 Hz, clock error, Bluetooth bursts, stalls, corrupted bytes, disconnects) →
//! serial bridge → recorder; checked against the simulator's truth. And the bridge and the
//! calibrator killed and restarted while the unit streams.
//!
//! Set GAIT_LONG_TESTS=1 for the full 10-minute run (CI does); otherwise 45 s.
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use gait_e2e::*;
use gait_schemas::Stamped;
use gait_schemas::v1::{ImuFlag, ImuRaw, NodeStatus};
use prost::Message;

struct Run {
    truth: serde_json::Value,
    imu: Vec<ImuRaw>,
    bridge_status: NodeStatus,
}

fn run_link(dir: &Path, sim_args: &[&str], bridge_params: &str, seconds: f64) -> Run {
    let tty = dir.join("tty");
    let truth_path = dir.join("truth.json");
    let recording = dir.join("link.mcap");
    let sim = Command::new(bin("gait"))
        .args(["sim", "--pty"])
        .arg(&tty)
        .args(["--duration", &seconds.to_string(), "--truth"])
        .arg(&truth_path)
        .args(sim_args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let launch = bridge_launch(dir, &tty, &recording, bridge_params);
    let launcher = start_launch(&launch);
    let sim_out = sim.wait_with_output().unwrap();
    assert!(
        sim_out.status.success(),
        "{}",
        String::from_utf8_lossy(&sim_out.stderr)
    );
    std::thread::sleep(Duration::from_secs(2));
    stop_launch(launcher);

    let truth: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&truth_path).unwrap()).unwrap();
    let (imu, bridge_status) = bridged_samples(&recording);
    Run {
        truth,
        imu,
        bridge_status,
    }
}

fn list(v: &serde_json::Value) -> BTreeSet<u64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect()
}

#[test]
fn faulty_bluetooth_link_loses_only_what_it_must_and_counts_it() {
    let long = std::env::var_os("GAIT_LONG_TESTS").is_some();
    let (seconds, disconnect_every) = if long { (600.0, "150") } else { (45.0, "13") };
    let dir = tempfile::tempdir().unwrap();
    let run = run_link(
        dir.path(),
        &[
            "--corrupt",
            "0.001",
            "--disconnect-every",
            disconnect_every,
            "--disconnect-ms",
            "1500",
            "--stall-every",
            "7",
            "--stall-ms",
            "300",
            "--clock-ppm",
            "60",
            "--seed",
            "7",
        ],
        "",
        seconds,
    );
    let t = &run.truth;
    // The link went down every `disconnect_every` seconds (one at the very end may or may not
    // fall inside the run).
    let outages = (seconds / disconnect_every.parse::<f64>().unwrap()) as u64;
    let disconnects = t["disconnects"].as_u64().unwrap();
    assert!(
        (outages.max(1) - 1..=outages).contains(&disconnects) && disconnects > 0,
        "{disconnects} disconnects in {seconds} s"
    );
    let first = t["first_streamed"].as_u64().unwrap();
    let last = t["last_streamed"].as_u64().unwrap();
    let not_sent = list(&t["not_sent"]);
    let damaged = list(&t["damaged"]);
    let intact: BTreeSet<u64> = (first..=last)
        .filter(|k| !not_sent.contains(k) && !damaged.contains(k))
        .collect();

    let mut published: BTreeMap<u64, u32> = BTreeMap::new();
    for m in &run.imu {
        *published.entry(m.device_counter_unwrapped).or_default() += 1;
    }
    let duplicates: Vec<_> = published.iter().filter(|(_, n)| **n > 1).collect();
    assert!(duplicates.is_empty(), "published twice: {duplicates:?}");
    let missing: Vec<_> = intact
        .iter()
        .filter(|k| !published.contains_key(k))
        .take(10)
        .collect();
    assert!(
        missing.is_empty(),
        "intact samples not published: {missing:?} (of {})",
        intact.len()
    );
    let wrong: Vec<_> = published
        .keys()
        .filter(|k| !intact.contains(k))
        .take(10)
        .collect();
    assert!(
        wrong.is_empty(),
        "damaged or unsent samples published: {wrong:?}"
    );

    // Every sample that did not arrive is counted in the bridge's status.
    let first_published = *published.keys().next().unwrap();
    let last_published = *published.keys().last().unwrap();
    let expected_lost = (last_published - first_published + 1) - published.len() as u64;
    assert_eq!(
        run.bridge_status.counters["lost_samples"] as u64,
        expected_lost
    );
    assert_eq!(run.bridge_status.sequence_gaps, expected_lost);
    assert!(run.bridge_status.counters["crc_errors"] > 0.0);
    // Every disconnect, and the end of the simulator.
    assert_eq!(
        run.bridge_status.counters["reconnects"] as u64,
        disconnects + 1
    );

    // Sample times: within 1 ms of the simulator's clock, never the bursty receive time.
    let t0 = t["t0_unix_ns"].as_u64().unwrap() as f64;
    let fs = t["fs_hz"].as_f64().unwrap();
    let mut worst = 0f64;
    let mut worst_at = 0f64;
    let mut worst_rx = 0f64;
    for m in &run.imu {
        let truth = t0 + m.device_counter_unwrapped as f64 * 1e9 / fs;
        let error = (m.stamp_ns().unwrap() as f64 - truth).abs();
        if error > worst {
            worst = error;
            worst_at = (m.device_counter_unwrapped - first) as f64 / fs;
        }
        let rx = gait_schemas::time::ns_from_timestamp(m.host_receive_time.as_ref().unwrap())
            .unwrap() as f64;
        worst_rx = worst_rx.max(rx - truth);
    }
    eprintln!(
        "{} intact of {} streamed; {} lost counted; worst stamp error {:.3} ms at {worst_at:.1} s (receive times up to {:.1} ms late); drift estimate {:.1} ppm",
        intact.len(),
        last - first + 1,
        expected_lost,
        worst / 1e6,
        worst_rx / 1e6,
        run.bridge_status.counters["clock_drift_ppm"]
    );
    assert!(
        worst < 1e6,
        "worst stamp error {:.3} ms, {worst_at:.1} s into the stream",
        worst / 1e6
    );
    assert!(
        worst_rx > 20e6,
        "the link was bursty (else this test proves nothing)"
    );
    let gaps = run
        .imu
        .iter()
        .filter(|m| m.flags & ImuFlag::GapBefore as u32 != 0)
        .count();
    assert!(gaps > 0);
}

#[test]
fn legacy_frames_are_bridged_and_flagged() {
    let dir = tempfile::tempdir().unwrap();
    let run = run_link(
        dir.path(),
        &["--legacy", "--source", "still", "--clock-ppm", "0"],
        ", legacy: true",
        8.0,
    );
    let t = &run.truth;
    let streamed = t["last_streamed"].as_u64().unwrap() - t["first_streamed"].as_u64().unwrap() + 1;
    assert!(
        run.imu.len() as u64 >= streamed - 2 && run.imu.len() as u64 <= streamed,
        "{} of {streamed}",
        run.imu.len()
    );
    assert!(
        run.imu
            .iter()
            .all(|m| m.flags & ImuFlag::LegacyFrame as u32 != 0)
    );
    // Still, z up, ±8 g: about 1 g on z.
    let z = run.imu[100].acc_z as f64 * run.imu[100].acc_mps2_per_count;
    assert!((z - 9.81).abs() < 0.2, "{z}");
}

#[test]
fn the_bridge_waits_for_a_device_that_is_not_there_yet() {
    let dir = tempfile::tempdir().unwrap();
    let tty = dir.path().join("late-tty");
    let recording = dir.path().join("late.mcap");
    let launch = bridge_launch(dir.path(), &tty, &recording, "");
    let launcher = start_launch(&launch);
    std::thread::sleep(Duration::from_secs(3));
    let sim = Command::new(bin("gait"))
        .args(["sim", "--pty"])
        .arg(&tty)
        .args(["--duration", "5", "--source", "still"])
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", text(&sim));
    std::thread::sleep(Duration::from_secs(1));
    interrupt(&launcher);
    let out = launcher.wait_with_output().unwrap();
    assert!(
        text(&out).contains("retrying until it is"),
        "{}",
        text(&out)
    );
    let n = on_topic(&read_independently(&recording), "gait/lb01/imu/raw").len();
    assert!(n > 238 * 3, "{n} samples");
}

#[test]
fn tcp_link_with_a_csv_source_in_sensor_counts() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let recording = dir.path().join("tcp.mcap");
    let sim = Command::new(bin("gait"))
        .args([
            "sim",
            "--tcp",
            &format!("127.0.0.1:{port}"),
            "--duration",
            "6",
            "--burst-ms",
            "0",
        ])
        .arg("--source")
        .arg(format!(
            "csv:{}",
            repo().join("recordings/lab-walk.imu.csv").display()
        ))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let endpoint = std::path::PathBuf::from(format!("tcp://127.0.0.1:{port}"));
    let launch = bridge_launch(dir.path(), &endpoint, &recording, "");
    let launcher = start_launch(&launch);
    let sim_out = sim.wait_with_output().unwrap();
    assert!(sim_out.status.success());
    std::thread::sleep(Duration::from_secs(1));
    stop_launch(launcher);
    let messages = read_independently(&recording);
    let imu: Vec<ImuRaw> = on_topic(&messages, "gait/lb01/imu/raw")
        .iter()
        .map(|m| ImuRaw::decode(m.data.as_slice()).unwrap())
        .collect();
    assert!(imu.len() > 238 * 3, "{}", imu.len());
    // The lab walk has x up: about +1 g on x on average, in ±8 g counts.
    let mean_x: f64 = imu
        .iter()
        .map(|m| m.acc_x as f64 * m.acc_mps2_per_count)
        .sum::<f64>()
        / imu.len() as f64;
    assert!((mean_x - 9.81).abs() < 0.6, "{mean_x}");
    assert!(!on_topic(&messages, "gait/lb01/device").is_empty());
}

/// kill -9 of the calibrator, then of the serial bridge, each restarted by the launcher, while
/// the simulated unit streams a walk at 238 Hz over `link` (`pty` or `tcp`): each costs under
/// a second of samples, and every one is counted. The launcher counts both restarts and their
/// signal; the calibrator counts its input's sequence starting again and, from the device's
/// clock, the samples no bridge read (`samples_lost_at_bridge_restarts`), and flags the first
/// after them; the recording shows each topic's publisher restart. The restarted bridge's
/// samples go on from the device's counter, stamped from its clock as before (the simulator's
/// truth), in order, none twice. Returns the samples the bridge's restart lost.
fn bridge_and_calibrator_killed(link: &str) -> u64 {
    use gait_schemas::v1::ImuCalibrated;
    let dir = tempfile::tempdir().unwrap();
    let (sim_link, bridge_port) = match link {
        "pty" => {
            let tty = dir.path().join("tty").display().to_string();
            (["--pty".to_owned(), tty.clone()], tty)
        }
        _ => {
            let address = format!("127.0.0.1:{}", free_port());
            (
                ["--tcp".to_owned(), address.clone()],
                format!("tcp://{address}"),
            )
        }
    };
    let truth_path = dir.path().join("truth.json");
    let recording = dir.path().join("session.mcap");
    let calibration = dir.path().join("unit.json");
    write_calibration(&calibration, [0.0, 0.0, 0.0]);
    let sim = Command::new(bin("gait"))
        .arg("sim")
        .args(&sim_link)
        .args(["--duration", "18", "--source", "walk", "--truth"])
        .arg(&truth_path)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let restart = "restart: always, restart_delay_s: 0.2";
    let launch = write_launch(
        dir.path(),
        free_port(),
        &format!(
            "  - {{ id: recorder, bin: gait-recorder, params: {{ output: '{}' }} }}\n  - {{ id: calibrator, bin: gait-calibrator, params: {{ calibration: '{}', axes: 'x=up,y=right,z=forward' }}, {restart} }}\n  - {{ id: serial-bridge, bin: gait-serial-bridge, params: {{ port: '{bridge_port}', max-retry-s: 0.2 }}, {restart} }}\n",
            recording.display(),
            calibration.display(),
        ),
    );
    let launcher = start_launch(&launch);
    let kill = |name: &str| {
        let pid = child_named(launcher.id(), name).unwrap_or_else(|| panic!("no {name} running"));
        sigkill(pid);
    };
    std::thread::sleep(Duration::from_secs(6));
    kill("gait-calibrator");
    std::thread::sleep(Duration::from_secs(5));
    kill("gait-serial-bridge");
    let sim = sim.wait_with_output().unwrap();
    assert!(sim.status.success(), "{}", text(&sim));
    // The restarted bridge holds its first 2 s to fit the device's clock.
    std::thread::sleep(Duration::from_secs(3));
    let log = text(&stop_launch(launcher));
    let messages = read_independently(&recording);
    let raw: Vec<ImuRaw> = on_topic(&messages, "gait/lb01/imu/raw")
        .iter()
        .map(|m| ImuRaw::decode(m.data.as_slice()).unwrap())
        .collect();
    let calibrated: Vec<ImuCalibrated> = on_topic(&messages, "gait/lb01/imu/calibrated")
        .iter()
        .map(|m| ImuCalibrated::decode(m.data.as_slice()).unwrap())
        .collect();
    let second: u64 = 238;

    // The device's samples: in order, none twice; at most one hole (the bridge's outage),
    // under a second.
    let counters: Vec<u64> = raw.iter().map(|m| m.device_counter_unwrapped).collect();
    assert!(
        counters.len() as u64 > 12 * second,
        "{} samples\n{log}",
        counters.len()
    );
    assert!(
        counters.windows(2).all(|w| w[0] < w[1]),
        "{link}: the samples are not in order, or some twice"
    );
    let holes: Vec<(u64, u64)> = counters
        .windows(2)
        .filter(|w| w[1] > w[0] + 1)
        .map(|w| (w[0], w[1] - w[0] - 1))
        .collect();
    let lost: u64 = holes.iter().map(|h| h.1).sum();
    eprintln!("{link}: the bridge's restart lost {lost} samples {holes:?} (after sample, lost)");
    assert!(
        holes.len() <= 1 && lost <= second,
        "{link}: {holes:?}\n{log}"
    );
    // Stamped from the device's clock before and after the restart (where its numbering
    // started again).
    let restarted = raw
        .windows(2)
        .position(|w| w[1].header.as_ref().unwrap().seq < w[0].header.as_ref().unwrap().seq)
        .map(|i| i + 1)
        .unwrap_or_else(|| panic!("{link}: the bridge's numbering did not start again"));
    let truth: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&truth_path).unwrap()).unwrap();
    let t0 = truth["t0_unix_ns"].as_u64().unwrap() as f64;
    let fs = truth["fs_hz"].as_f64().unwrap();
    let worst = |s: &[ImuRaw]| {
        s.iter()
            .map(|m| {
                (m.stamp_ns().unwrap() as f64 - (t0 + m.device_counter_unwrapped as f64 * 1e9 / fs))
                    .abs()
                    / 1e6
            })
            .fold(0.0, f64::max)
    };
    let (before, after) = raw.split_at(restarted);
    eprintln!(
        "{link}: worst stamp error before / after the bridge's restart: {:.3} / {:.3} ms",
        worst(before),
        worst(after)
    );
    assert!(worst(before) < 1.0 && worst(after) < 1.0, "{link}");

    // The calibrator's outage: the raw samples it did not calibrate, one run under a second.
    let stamps: std::collections::BTreeSet<u64> =
        calibrated.iter().map(|c| c.stamp_ns().unwrap()).collect();
    let (first, last) = (*stamps.first().unwrap(), *stamps.last().unwrap());
    let uncalibrated: Vec<usize> = raw
        .iter()
        .enumerate()
        .filter(|(_, m)| {
            let t = m.stamp_ns().unwrap();
            (first..=last).contains(&t) && !stamps.contains(&t)
        })
        .map(|(i, _)| i)
        .collect();
    eprintln!(
        "{link}: the calibrator's restart lost {} samples",
        uncalibrated.len()
    );
    assert!(
        uncalibrated.windows(2).all(|w| w[1] == w[0] + 1),
        "{link}: raw samples not calibrated outside the calibrator's outage"
    );
    assert!(uncalibrated.len() as u64 <= second, "{link}");

    // On the bus, and in the recording.
    let status = |topic: &str| last_status(&messages, topic, &log);
    let launcher = status("gait/lb01/status/launcher");
    for node in ["calibrator", "serial-bridge"] {
        assert_eq!(
            (
                launcher.counters.get(&format!("restarts.{node}")),
                launcher.counters.get(&format!("last_exit.{node}"))
            ),
            (Some(&1.0), Some(&-9.0)),
            "{node}: {launcher:?}"
        );
    }
    // The calibrator, restarted before the bridge, saw the bridge's numbering start again.
    let calibrator = status("gait/lb01/status/calibrator");
    assert_eq!(
        (
            calibrator.counters.get("sequence_resets"),
            calibrator.counters.get("samples_lost_at_bridge_restarts")
        ),
        (Some(&1.0), Some(&(lost as f64))),
        "{link}: {calibrator:?}"
    );
    let flagged: Vec<u64> = calibrated
        .iter()
        .filter(|c| c.flags & ImuFlag::GapBefore as u32 != 0)
        .map(|c| c.stamp_ns().unwrap())
        .collect();
    let expected: Vec<u64> = holes.iter().map(|_| after[0].stamp_ns().unwrap()).collect();
    assert_eq!(flagged, expected, "{link}");
    let info = info_json(&recording);
    for topic in ["gait/lb01/imu/raw", "gait/lb01/imu/calibrated"] {
        assert_eq!(
            info["topics"][topic]["publisher_restarts"], 1,
            "{topic}: {}",
            info["topics"][topic]
        );
    }
    lost
}

/// On a serial port (here a pseudo-terminal, as /dev/rfcomm0) the kernel holds what the
/// device sends while no bridge reads: a restarted bridge reads on where the killed one
/// stopped.
#[test]
fn a_killed_bridge_or_calibrator_on_a_serial_port_costs_under_a_second() {
    bridge_and_calibrator_killed("pty");
}

/// On a link that closes with its reader (TCP here; Bluetooth's RFCOMM socket likewise) the
/// device's samples of the bridge's outage are lost: counted from the device's clock.
#[test]
fn a_killed_bridge_on_a_closing_link_loses_under_a_second_and_counts_it() {
    let lost = bridge_and_calibrator_killed("tcp");
    assert!(
        lost > 0,
        "the link closed with the bridge: its outage was lost"
    );
}
