//! A lab across machines, secured by the example configs of `launch/zenoh/`: the lab PC's router
//! asks every connection for a user and password and lets a viewer only watch; the launcher hands
//! the config to its nodes; a second machine's router (here another launcher on loopback) logs in
//! as the viewer and records the lab's streams; what the viewer publishes never reaches the lab;
//! a wrong password gets nothing.
use std::time::Duration;

use gait_e2e::*;

/// An example config of `launch/zenoh/` with its relative paths made absolute (the tests do not
/// run from the repository's root) and `replace` applied.
fn example_config(
    dir: &std::path::Path,
    name: &str,
    replace: &[(&str, &str)],
) -> std::path::PathBuf {
    let zenoh = repo().join("launch/zenoh");
    let mut text = std::fs::read_to_string(zenoh.join(name)).unwrap();
    for (from, to) in replace {
        assert!(text.contains(from), "{name} has no `{from}`");
        text = text.replace(from, to);
    }
    text = text.replace("\"launch/zenoh/", &format!("\"{}/", zenoh.display()));
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn launch_file(
    dir: &std::path::Path,
    listen: &str,
    config: &std::path::Path,
    device: &str,
    nodes: &str,
) -> std::path::PathBuf {
    let path = dir.join(format!("{device}.yaml"));
    std::fs::write(
        &path,
        format!(
            "name: e2e-{device}\ndevice: {device}\nrouter:\n  listen: [{listen}]\n  config: '{}'\nnodes:\n{nodes}",
            config.display()
        ),
    )
    .unwrap();
    path
}

fn recorder_and_replay(out: &std::path::Path, replay_args: &str) -> String {
    format!(
        "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n  - id: replay\n    bin: gait-replay\n    args: ['{}'{replay_args}]\n    params: {{ loop: true, wait-for-subscribers: 0 }}\n",
        out.display(),
        repo().join("recordings/lab-walk.mcap").display()
    )
}

/// The lab's IMU samples in the recordings a client wrote into `out` (none if it wrote none).
fn lab_samples_received(out: &std::path::Path) -> usize {
    std::fs::read_dir(out)
        .map(|d| {
            d.flatten()
                .filter(|e| e.path().extension().is_some_and(|x| x == "mcap"))
                .map(|e| {
                    read_independently(&e.path())
                        .iter()
                        .filter(|m| m.topic.starts_with("gait/lb01/imu"))
                        .count()
                })
                .sum()
        })
        .unwrap_or(0)
}

/// Stops a client with SIGTERM: one the router refused is still inside Zenoh's (blocking) open,
/// without a handler of its own, and a SIGINT is ignored there when the test runs in the
/// background of a non-interactive shell (as CI may); SIGTERM ends it either way.
fn terminate(child: &std::process::Child) {
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
    .expect("sending SIGTERM");
}

/// `gait record` into `out` (with a Zenoh config), connected to `endpoint`, in the background.
fn record_for(
    out: &std::path::Path,
    config: Option<&std::path::Path>,
    endpoint: &str,
) -> std::process::Child {
    let mut command = std::process::Command::new(bin("gait"));
    command.args(["record", "-o"]).arg(out);
    if let Some(config) = config {
        command.arg("--zenoh-config").arg(config);
    }
    command
        .args(["--connect", endpoint])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn a_password_protected_lab_and_a_viewer_that_only_watches() {
    let dir = tempfile::tempdir().unwrap();
    let (lab_port, viewer_port) = (free_port(), free_port());
    // The example's users and one more, `nobody`, who may log in but has no rights.
    let users = dir.path().join("users.txt");
    let mut dictionary =
        std::fs::read_to_string(repo().join("launch/zenoh/lab-users.txt")).unwrap();
    dictionary.push_str("nobody:change-me-nobody\n");
    std::fs::write(&users, dictionary).unwrap();
    let users_path = format!("\"{}\"", users.display());
    let lab_config = example_config(
        dir.path(),
        "lab.json5",
        &[("\"launch/zenoh/lab-users.txt\"", &users_path)],
    );
    let viewer_config = example_config(
        dir.path(),
        "viewer.json5",
        &[(
            "tcp/192.168.1.10:7447",
            &format!("tcp/127.0.0.1:{lab_port}"),
        )],
    );
    let (lab_out, viewer_out, intruder_out, nobody_out) = (
        dir.path().join("lab"),
        dir.path().join("viewer"),
        dir.path().join("intruder"),
        dir.path().join("nobody"),
    );
    // The lab: its graph logs in with the config the launcher hands it.
    let lab = start_launch(&launch_file(
        dir.path(),
        &format!("tcp/127.0.0.1:{lab_port}"),
        &lab_config,
        "lb01",
        &recorder_and_replay(&lab_out, ""),
    ));
    std::thread::sleep(Duration::from_secs(2));
    // The viewer's machine records what it receives, and tries to publish a device of its own.
    let viewer = start_launch(&launch_file(
        dir.path(),
        &format!("tcp/127.0.0.1:{viewer_port}"),
        &viewer_config,
        "lb09",
        &recorder_and_replay(&viewer_out, ", '--remap', 'gait/lb01=gait/lb09'"),
    ));
    // A client with a wrong password.
    let wrong = dir.path().join("intruder.json5");
    let guess = std::fs::read_to_string(&viewer_config)
        .unwrap()
        .replace("change-me-viewer", "guess");
    std::fs::write(&wrong, guess).unwrap();
    let lab_endpoint = format!("tcp/127.0.0.1:{lab_port}");
    let intruder = record_for(&intruder_out, Some(&wrong), &lab_endpoint);
    // A user the router knows but gives no rights to.
    let nobody_config = dir.path().join("nobody.json5");
    let nobody_text = std::fs::read_to_string(&viewer_config)
        .unwrap()
        .replace("user: \"viewer\"", "user: \"nobody\"")
        .replace("change-me-viewer", "change-me-nobody");
    std::fs::write(&nobody_config, nobody_text).unwrap();
    let nobody = record_for(&nobody_out, Some(&nobody_config), &lab_endpoint);
    std::thread::sleep(Duration::from_secs(8));
    terminate(&intruder);
    terminate(&nobody);
    let intruder = intruder.wait_with_output().unwrap();
    let nobody = nobody.wait_with_output().unwrap();
    let viewer_log = text(&stop_launch(viewer));
    let lab_log = text(&stop_launch(lab));

    let lab_messages = read_independently(&only_recording(&lab_out));
    let lab_imu = on_topic(&lab_messages, "gait/lb01/imu/calibrated").len();
    assert!(
        lab_imu > 300,
        "the lab's graph ran: {lab_imu} samples\n{lab_log}"
    );
    assert!(
        on_topic(&lab_messages, "gait/lb09/imu/calibrated").is_empty(),
        "the viewer published into the lab"
    );
    let viewer_messages = read_independently(&only_recording(&viewer_out));
    let watched = on_topic(&viewer_messages, "gait/lb01/imu/calibrated").len();
    assert!(
        watched > 200,
        "the viewer's machine recorded the lab's stream: {watched} samples\n{viewer_log}"
    );
    // Its own replay is there: it published, the lab's router kept it out.
    assert!(!on_topic(&viewer_messages, "gait/lb09/imu/calibrated").is_empty());
    // The intruder got nothing: no recording with a message of the lab.
    let intruder_text = text(&intruder);
    assert_eq!(lab_samples_received(&intruder_out), 0, "{intruder_text}");
    assert!(!intruder_text.contains("panicked"), "{intruder_text}");
    // Refused, it backs off (50 ms doubling to 4 s: 8 attempts in 8 s; every 0.5 s it was 20).
    let refusals = intruder_text.matches("ERROR").count();
    assert!(
        (1..=10).contains(&refusals),
        "{refusals} refusals in 8 s:\n{intruder_text}"
    );
    // Stopped while it waits, it says why it never got in.
    assert!(
        intruder_text.contains(&format!(
            "stopped while waiting for the router at {lab_endpoint} (not there, or it refuses this client"
        )),
        "{intruder_text}"
    );
    // `nobody` is let in (no refusal) and receives nothing: the ACL denies by default.
    let nobody_text = text(&nobody);
    assert!(!nobody_text.contains("close message"), "{nobody_text}");
    assert_eq!(lab_samples_received(&nobody_out), 0, "{nobody_text}");
}

/// The TLS example: the router's certificate (a test authority's, in tests/e2e/fixtures/tls) is
/// checked by every node the launcher starts, and the graph records through the encrypted link;
/// a client that does not trust that authority gets nothing.
#[test]
fn a_graph_over_tls() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let fixtures = repo().join("tests/e2e/fixtures/tls");
    let certs = format!("\"{}/", fixtures.display());
    let config = example_config(
        dir.path(),
        "tls.json5",
        &[("\"launch/zenoh/certs/", &certs)],
    );
    let out = dir.path().join("out");
    let launcher = start_launch(&launch_file(
        dir.path(),
        &format!("tls/localhost:{port}"),
        &config,
        "lb01",
        &recorder_and_replay(&out, ""),
    ));
    // A client with the system's authorities only: the test authority is not among them.
    let stranger_out = dir.path().join("stranger");
    let stranger = record_for(&stranger_out, None, &format!("tls/localhost:{port}"));
    std::thread::sleep(Duration::from_secs(7));
    terminate(&stranger);
    let stranger = stranger.wait_with_output().unwrap();
    let log = text(&stop_launch(launcher));
    let messages = read_independently(&only_recording(&out));
    let n = on_topic(&messages, "gait/lb01/imu/calibrated").len();
    assert!(n > 300, "recorded over TLS: {n} samples\n{log}");
    assert_eq!(
        lab_samples_received(&stranger_out),
        0,
        "{}",
        text(&stranger)
    );
}
