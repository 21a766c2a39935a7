//! The launcher's supervision: ordered stop on Ctrl-C, restart policy, a busy router port.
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

/// The child of `parent` whose executable name starts with `name` (the kernel keeps 15 bytes).
fn child_named(parent: u32, name: &str) -> Option<i32> {
    let short = &name[..name.len().min(15)];
    std::fs::read_dir("/proc")
        .ok()?
        .flatten()
        .find_map(|entry| {
            let pid: i32 = entry.file_name().to_str()?.parse().ok()?;
            let stat = std::fs::read_to_string(entry.path().join("stat")).ok()?;
            // pid (comm) state ppid ...
            let (comm, rest) = stat.split_once(") ")?;
            let comm = comm.split_once(" (")?.1;
            let ppid: u32 = rest.split_whitespace().nth(1)?.parse().ok()?;
            (ppid == parent && comm == short).then_some(pid)
        })
}

/// A node killed with SIGKILL and restarted (`restart: always`) shows on the bus: the launcher's
/// status counts the restart and its signal, and the node downstream counts its input's sequence
/// starting again, both in the recording.
#[test]
fn a_restart_is_published_and_counted_downstream() {
    use gait_schemas::v1::NodeStatus;
    use prost::Message;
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
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(filter),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap();
    std::thread::sleep(Duration::from_secs(5));
    let log = text(&stop_launch(launcher));
    assert!(log.contains("restart 1/5"), "{log}");
    let messages = read_independently(&only_recording(&out));
    let last = |topic: &str| {
        let found = on_topic(&messages, topic);
        let m = found
            .last()
            .unwrap_or_else(|| panic!("no {topic} in the recording\n{log}"));
        NodeStatus::decode(m.data.as_slice()).unwrap()
    };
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
}
