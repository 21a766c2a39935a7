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
