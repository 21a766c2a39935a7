//! The launcher's supervision: ordered stop on Ctrl-C, restart policy, a busy router port.
use std::path::Path;
use std::time::Duration;

use gait_e2e::*;

#[test]
fn ctrl_c_stops_the_nodes_in_reverse_order_and_the_recording_is_finished() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let launch = write_launch(
        dir.path(),
        free_port(),
        &format!(
            "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n  - id: replay\n    bin: gait-replay\n    args: ['{}']\n    params: {{ loop: true }}\n",
            out.display(),
            repo().join("recordings/lab-walk.mcap").display()
        ),
    );
    let child = start_launch(&launch);
    std::thread::sleep(Duration::from_secs(4));
    interrupt(&child);
    let output = child.wait_with_output().unwrap();
    let log = text(&output);
    assert!(output.status.success(), "{log}");
    let replay_stopped = log.find("stopped `replay`").expect(&log);
    let recorder_stopped = log.find("stopped `recorder`").expect(&log);
    assert!(
        replay_stopped < recorder_stopped,
        "recorder stops last:\n{log}"
    );
    let recording = only_recording(&out);
    let messages = read_independently(&recording);
    let n = on_topic(&messages, "gait/lb01/imu/calibrated").len();
    assert!(n > 200, "about 4 s at 100 Hz recorded, got {n}");
}

#[test]
fn a_failing_node_is_restarted_per_policy_then_the_launch_fails() {
    let dir = tempfile::tempdir().unwrap();
    let launch = write_launch(
        dir.path(),
        free_port(),
        "  - id: flaky\n    bin: sh\n    args: ['-c', 'echo attempt; exit 3']\n    restart: on-failure\n    max_restarts: 2\n    restart_delay_s: 0.1\n    wait_ready: false\n",
    );
    let output = gait(&["launch", &launch.to_string_lossy()]);
    let log = text(&output);
    assert_clean_failure(&output, "node `flaky` failed (exit status: 3)");
    assert_eq!(log.matches("[flaky] attempt").count(), 3, "{log}");
    assert!(log.contains("restart 2/2"), "{log}");
}

#[test]
fn a_busy_router_port_is_a_clear_error() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let dir = tempfile::tempdir().unwrap();
    let launch = write_launch(
        dir.path(),
        port,
        "  - id: a\n    bin: sh\n    args: ['-c', 'sleep 30']\n    wait_ready: false\n",
    );
    let output = gait(&["launch", &launch.to_string_lossy()]);
    assert_clean_failure(&output, "cannot start the Zenoh router");
    drop(listener);
}

/// A node killed with SIGKILL and restarted (`restart: always`) shows on the bus: the launcher's
/// status counts the restart and its signal, and the node downstream counts its input's sequence
/// starting again, both in the recording.
#[test]
fn a_restart_is_published_and_counted_downstream() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let launch = write_launch(
        dir.path(),
        free_port(),
        &format!(
            "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n  - id: event-detector\n    bin: gait-event-detector\n  - id: orientation-filter\n    bin: gait-orientation-filter\n    restart: always\n    restart_delay_s: 0.2\n  - id: replay\n    bin: gait-replay\n    args: ['{}']\n    params: {{ loop: true }}\n",
            out.display(),
            repo().join("recordings/lab-walk.mcap").display()
        ),
    );
    let launcher = start_launch(&launch);
    let started = std::time::Instant::now();
    let filter = loop {
        if let Some(pid) = child_named(launcher.id(), "gait-orientation-filter") {
            break pid;
        }
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "no orientation filter started"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    std::thread::sleep(Duration::from_secs(4));
    sigkill(filter);
    std::thread::sleep(Duration::from_secs(5));
    let log = text(&stop_launch(launcher));
    assert!(log.contains("restart 1/5"), "{log}");
    let messages = read_independently(&only_recording(&out));
    let last = |topic: &str| last_status(&messages, topic, &log);
    let launcher = last("gait/lb01/status/launcher");
    assert_eq!(
        launcher.counters.get("restarts.orientation-filter"),
        Some(&1.0),
        "{launcher:?}"
    );
    assert_eq!(
        launcher.counters.get("last_exit.orientation-filter"),
        Some(&-9.0),
        "{launcher:?}"
    );
    assert!(launcher.message.contains("restart 1/5"), "{launcher:?}");
    let detector = last("gait/lb01/status/event-detector");
    assert_eq!(
        detector.counters.get("sequence_resets"),
        Some(&1.0),
        "{detector:?}"
    );
    // The recording shows it too.
    let info = info_json(&only_recording(&out));
    let orientation = &info["topics"]["gait/lb01/orientation"];
    assert_eq!(orientation["publisher_restarts"], 1, "{orientation}");
    assert!(
        log.contains("gait/lb01/orientation: the sequence started again"),
        "{log}"
    );
}

/// One run of a walk through the analysis graph, with `victim` killed (SIGKILL) at `kill_after`
/// and restarted: the recording's messages and the wall clock (Unix ns) of the kill.
fn walk_with_a_kill(
    walk: &Path,
    victim: Option<&str>,
    kill_after: Duration,
) -> (Vec<gait_io::RecordedMessage>, Option<u64>) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let restart = "restart: always, restart_delay_s: 0.2";
    let launch = write_launch(
        dir.path(),
        free_port(),
        &format!(
            "  - {{ id: recorder, bin: gait-recorder, params: {{ output: '{}' }} }}\n  - {{ id: parameter-estimator, bin: gait-parameter-estimator, params: {{ leg-length: 0.95 }}, {restart} }}\n  - {{ id: event-detector, bin: gait-event-detector, {restart} }}\n  - {{ id: orientation-filter, bin: gait-orientation-filter, {restart} }}\n  - {{ id: replay, bin: gait-replay, args: ['{}'], params: {{ rate: 4 }}, on_exit: shutdown }}\n",
            out.display(),
            walk.display()
        ),
    );
    let launcher = start_launch(&launch);
    let mut killed_at = None;
    if let Some(victim) = victim {
        std::thread::sleep(kill_after);
        let pid = child_named(launcher.id(), &format!("gait-{victim}"))
            .unwrap_or_else(|| panic!("no {victim} running"));
        killed_at = Some(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64,
        );
        sigkill(pid);
    }
    let output = launcher.wait_with_output().unwrap();
    assert!(output.status.success(), "{}", text(&output));
    let recording = gait_io::Recording::open(&only_recording(&out)).unwrap();
    (recording.messages().unwrap(), killed_at)
}

/// kill -9 of any analysis node, restarted by the launcher, costs only what was inside it and
/// the time it was away: the contacts, their sides and the steps of the session equal those of
/// the same walk without the kill, but for the ones in the detector's window before the kill
/// (a contact waits up to 6.85 s for its side) and in the outage. The restarted nodes come back
/// in step: the detector's intervals and the gate's blocks lie on the stream's clock, and the
/// estimator takes a restarted detector's bouts as new ones. (A restarted orientation filter
/// converges again: step lengths differ by millimetres for seconds after it, as checked.)
#[test]
fn a_killed_analysis_node_costs_only_its_outage() {
    use gait_schemas::Stamped;
    use gait_schemas::v1::{GaitEvent, GaitEventType, ImuCalibrated, Step};
    use prost::Message;
    let Some(csv) = shared_data("mobgap-lab/HA-001_Test11_Trial1.imu.csv") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let walk = dir.path().join("walk.mcap");
    let imported = gait(&[
        "import",
        &csv.to_string_lossy(),
        "--axes",
        "x=up,y=right,z=forward",
        "--start-time",
        "2024-01-01T10:00:00.123Z",
        "-o",
        &walk.to_string_lossy(),
    ]);
    assert!(imported.status.success(), "{}", text(&imported));
    let victims = [
        None,
        Some("orientation-filter"),
        Some("event-detector"),
        Some("parameter-estimator"),
    ];
    // The four runs at once (4× real time: ~37 s each; at 8× a restart's wall time, longer on a
    // loaded machine, cost twice the stream and its contacts).
    let runs: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = victims
            .iter()
            .map(|v| {
                let walk = &walk;
                s.spawn(move || walk_with_a_kill(walk, *v, Duration::from_secs(12)))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    type Contacts = Vec<(u64, i32)>;
    /// Contacts (stamp, side), steps (stamp, length), the recorder's clock (log time, stamp).
    type Streams = (Contacts, Vec<(u64, f64)>, Vec<(u64, u64)>);
    let read = |messages: &[gait_io::RecordedMessage]| -> Streams {
        let (mut contacts, mut steps, mut clock) = (Vec::new(), Vec::new(), Vec::new());
        for m in messages {
            match m.topic.as_str() {
                "gait/lb01/events" => {
                    let e = GaitEvent::decode(m.data.as_slice()).unwrap();
                    if e.r#type == GaitEventType::InitialContact as i32 {
                        contacts.push((e.stamp_ns().unwrap(), e.side));
                    }
                }
                "gait/lb01/steps" => {
                    let s = Step::decode(m.data.as_slice()).unwrap();
                    steps.push((s.stamp_ns().unwrap(), s.step_length_m));
                }
                "gait/lb01/imu/calibrated" => {
                    let c = ImuCalibrated::decode(m.data.as_slice()).unwrap();
                    clock.push((m.log_time, c.stamp_ns().unwrap()));
                }
                _ => {}
            }
        }
        (contacts, steps, clock)
    };
    let (control, control_steps, _) = read(&runs[0].0);
    assert!(control.len() >= 90, "{} contacts", control.len());
    for (victim, (messages, killed_at)) in victims.iter().zip(&runs).skip(1) {
        let victim = victim.unwrap();
        let (contacts, steps, clock) = read(messages);
        // The stream's time when the node was killed, and when it was back (its first status
        // after the kill), from the recorder's clock.
        let stream_at = |wall: u64| {
            clock
                .iter()
                .filter(|(log, _)| *log <= wall)
                .map(|(_, stamp)| *stamp)
                .max()
                .unwrap()
        };
        let killed = stream_at(killed_at.unwrap());
        assert!(
            control
                .iter()
                .any(|(t, _)| t.abs_diff(killed) < 2_000_000_000),
            "{victim}: killed where the walk has no contact (the test would prove nothing)"
        );
        let back = messages
            .iter()
            .filter(|m| m.topic == format!("gait/lb01/status/{victim}"))
            .map(|m| m.log_time)
            .find(|&t| t > killed_at.unwrap())
            .map(stream_at)
            .unwrap_or_else(|| panic!("{victim} did not come back"));
        // The detector's window before the kill, and after the outage 3 s (a restarted
        // detector has no samples before it) or, for the filter, the detector's window: a
        // restarted filter converges (τ 3 s) and its first estimates stay in that window (a
        // filter back 2.4 s after its kill changed a contact 3.7 s later).
        let after = match victim {
            "orientation-filter" => 7_000_000_000,
            _ => 3_000_000_000,
        };
        let (from, to) = (killed - 7_000_000_000, back + after);
        let outside = |t: &u64| *t < from || *t > to;
        let only = |a: &Contacts, b: &Contacts| -> Vec<u64> {
            a.iter().filter(|x| !b.contains(x)).map(|x| x.0).collect()
        };
        let lost = only(&control, &contacts);
        let extra = only(&contacts, &control);
        let secs = |t: u64| (t as f64 - killed as f64) * 1e-9;
        eprintln!(
            "{victim}: back {:.1} s after the kill (stream time); {} contacts lost, {} extra, from {:.1} to {:.1} s around it",
            secs(back),
            lost.len(),
            extra.len(),
            lost.iter()
                .chain(&extra)
                .map(|&t| secs(t))
                .fold(f64::INFINITY, f64::min),
            lost.iter()
                .chain(&extra)
                .map(|&t| secs(t))
                .fold(f64::NEG_INFINITY, f64::max),
        );
        let wrong: Vec<f64> = lost
            .iter()
            .chain(&extra)
            .filter(|t| outside(t))
            .map(|&t| secs(t))
            .collect();
        assert!(
            wrong.is_empty(),
            "{victim}: contacts differ outside the outage at {wrong:?} s from the kill"
        );
        assert!(lost.len() <= 12, "{victim}: {} contacts lost", lost.len());
        // Steps outside the window: the same ones, of the same length (to 1e-9 m), but that a
        // restarted orientation filter converges again: within 3 cm for 10 s, then 1 mm.
        let tolerance = |t: u64| match victim {
            "orientation-filter" if t < back + 10_000_000_000 => 0.03,
            "orientation-filter" => 1e-3,
            _ => 1e-9,
        };
        for (t, length) in control_steps.iter().filter(|(t, _)| outside(t)) {
            let other = steps.iter().find(|(u, _)| u == t).unwrap_or_else(|| {
                panic!(
                    "{victim}: the step ending {:.2} s from the kill is missing",
                    secs(*t)
                )
            });
            assert!(
                (other.1 - length).abs() <= tolerance(*t) || (other.1.is_nan() && length.is_nan()),
                "{victim}: step at {:.2} s: {} vs {length} m",
                secs(*t),
                other.1
            );
        }
    }
}

/// A recorder that stops reading for longer than Zenoh's default 5-s wait (a disk that stalls its
/// writes, a stopped process) holds the replay back instead of costing what the replay puts:
/// every message is recorded. With Zenoh's default the blocked links were closed ("Closing
/// transport!") and the replay went on into the void: 48 000 of an hour's 360 000 samples.
#[test]
fn a_recorder_stalled_for_seconds_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("long.mcap");
    let n = 150_000u64;
    still_imu_recording(&input, n, 0..0);
    let out = dir.path().join("out");
    // Stopped as soon as the replay runs, before most of its messages can have reached it.
    let (launcher, recorder) = recorder_and_replay(dir.path(), &input, &out, "", 0.0);
    let signal = |s| nix::sys::signal::kill(nix::unistd::Pid::from_raw(recorder), s).unwrap();
    signal(nix::sys::signal::Signal::SIGSTOP);
    std::thread::sleep(Duration::from_secs(7));
    signal(nix::sys::signal::Signal::SIGCONT);
    let output = launcher.wait_with_output().unwrap();
    let log = text(&output);
    assert!(output.status.success(), "{log}");
    assert!(!log.contains("Closing transport"), "{log}");
    let recorded = read_independently(&only_recording(&out));
    assert_eq!(
        on_topic(&recorded, "gait/lb01/imu/calibrated").len() as u64,
        n,
        "{log}"
    );
    let info = info_json(&only_recording(&out));
    let topic = &info["topics"]["gait/lb01/imu/calibrated"];
    assert_eq!(topic["missing_messages"], 0, "{topic}");
    assert_eq!(topic["publisher_restarts"], 0, "{topic}");
}

/// `gait info --json` of a recording.
/// A stream that lost messages before they reached the recorder (here a replayed recording with
/// a hole in its numbering, as a link closed and reopened leaves) is a recording with a hole:
/// the recorder says so as it happens and counts it in its status; `gait info` finds it in the file.
#[test]
fn a_hole_in_a_stream_shows_in_the_recording() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("holed.mcap");
    still_imu_recording(&input, 1000, 300..420);
    let out = dir.path().join("out");
    let (launcher, _) = recorder_and_replay(dir.path(), &input, &out, "", 0.0);
    let output = launcher.wait_with_output().unwrap();
    let log = text(&output);
    assert!(output.status.success(), "{log}");
    assert!(
        log.contains("gait/lb01/imu/calibrated: 120 messages missing before seq 420"),
        "{log}"
    );
    let recording = only_recording(&out);
    let info = info_json(&recording);
    let topic = &info["topics"]["gait/lb01/imu/calibrated"];
    assert_eq!(
        (
            &topic["messages"],
            &topic["missing_messages"],
            &topic["gaps"]
        ),
        (&880.into(), &120.into(), &1.into()),
        "{topic}"
    );
    let said = text(&gait(&["info", &recording.to_string_lossy()]));
    assert!(said.contains("120 messages MISSING in 1 gaps"), "{said}");
    assert!(said.contains("incomplete: 120 messages"), "{said}");
    // The recorder wrote what it saw into the file, and the catalogue lists it.
    assert_eq!(
        info["metadata"]["completeness"]["missing/gait/lb01/imu/calibrated"], "120",
        "{info}"
    );
    let listed = gait(&["sessions", &out.to_string_lossy(), "--json"]);
    let listed: serde_json::Value = serde_json::from_slice(&listed.stdout).unwrap();
    assert_eq!(listed[0]["missing_messages"], 120, "{listed}");
    let table = text(&gait(&["sessions", &out.to_string_lossy()]));
    assert!(table.contains("1 session(s) lack messages"), "{table}");
    // The file it came from says the same.
    let source = info_json(&input);
    assert_eq!(
        source["topics"]["gait/lb01/imu/calibrated"]["missing_messages"],
        120
    );
}

/// A recording of `n` IMU samples of a unit at rest, 100 Hz, in gait/lb01/imu/calibrated, but
/// for those numbered in `hole` (lost before they were recorded).
fn still_imu_recording(path: &Path, n: u64, hole: std::ops::Range<u64>) {
    use gait_schemas::v1::{Header, ImuCalibrated};
    use prost::Message;
    let mut w = gait_io::RecordingWriter::create(path, &Default::default()).unwrap();
    for i in (0..n).filter(|i| !hole.contains(i)) {
        let stamp = 1_700_000_000_000_000_000 + i * 10_000_000;
        let m = ImuCalibrated {
            header: Some(Header {
                stamp: Some(gait_schemas::time::timestamp_from_ns(stamp)),
                seq: i,
                ..Default::default()
            }),
            acc_mps2: Some(gait_schemas::foxglove::Vector3 {
                x: 0.0,
                y: 0.0,
                z: 9.81,
            }),
            gyr_radps: Some(Default::default()),
            ..Default::default()
        };
        let topic = "gait/lb01/imu/calibrated";
        w.write(
            topic,
            "gait.v1.ImuCalibrated",
            i as u32,
            stamp,
            stamp,
            &m.encode_to_vec(),
        )
        .unwrap();
    }
    w.finish().unwrap();
}

/// A launch of a recorder (with `recorder_keys` added to its entry) and a replay of `input` at
/// `rate` that ends the launch; returned once the replay runs, with the recorder's pid.
// The launcher is handed to the caller, which waits for it.
#[allow(clippy::zombie_processes)]
fn recorder_and_replay(
    dir: &Path,
    input: &Path,
    out: &Path,
    recorder_keys: &str,
    rate: f64,
) -> (std::process::Child, i32) {
    let launch = write_launch(
        dir,
        free_port(),
        &format!(
            "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n{recorder_keys}  - id: replay\n    bin: gait-replay\n    args: ['{}']\n    params: {{ rate: {rate} }}\n    on_exit: shutdown\n",
            out.display(),
            input.display()
        ),
    );
    let mut launcher = start_launch(&launch);
    let started = std::time::Instant::now();
    loop {
        let replay = child_named(launcher.id(), "gait-replay");
        let recorder = child_named(launcher.id(), "gait-recorder");
        if let (Some(_), Some(recorder)) = (replay, recorder) {
            return (launcher, recorder);
        }
        if started.elapsed() >= Duration::from_secs(60) {
            let _ = launcher.kill();
            let _ = launcher.wait();
            panic!("no replay and recorder running after a minute");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A replay whose only subscriber goes away (the recorder killed, back 3 s later) says so as it
/// happens and fails at the end with the count of messages that reached no one: Zenoh itself
/// publishes into nothing without a word.
#[test]
fn a_replay_into_nothing_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("still.mcap");
    still_imu_recording(&input, 1000, 0..0);
    let out = dir.path().join("out");
    let (launcher, recorder) = recorder_and_replay(
        dir.path(),
        &input,
        &out,
        "    restart: on-failure\n    restart_delay_s: 3\n",
        1.0,
    );
    std::thread::sleep(Duration::from_secs(2));
    sigkill(recorder);
    let output = launcher.wait_with_output().unwrap();
    let log = text(&output);
    assert!(!output.status.success(), "{log}");
    assert!(
        log.contains("nothing subscribes to gait/lb01/imu/calibrated any more"),
        "{log}"
    );
    let unheard: u64 = log
        .split("messages replayed while nothing subscribed (their subscribers had gone away): ")
        .nth(1)
        .and_then(|rest| rest.split(" of ").next())
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no count of unheard messages in\n{log}"));
    // About the 3 s the recorder was down, at 100 Hz.
    assert!((100..=600).contains(&unheard), "{unheard}\n{log}");
    // The recordings say it too: the restarted recorder's starts past the numbers the first one
    // holds, and the two files lack what went to no one.
    let mut files: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort();
    let calibrated: Vec<_> = files
        .iter()
        .map(|f| info_json(f)["topics"]["gait/lb01/imu/calibrated"].clone())
        .collect();
    assert_eq!(
        calibrated.len(),
        1,
        "{files:?}: one recording after the restart (the killed one is a .part)"
    );
    let restarted = &calibrated[0];
    let first = restarted["first_sequence"].as_u64().unwrap();
    assert!(first >= unheard, "{restarted}");
    assert_eq!(
        restarted["messages"].as_u64().unwrap(),
        1000 - first,
        "{restarted}"
    );
}
