//! A lab across machines, secured by the example configs of `launch/zenoh/`: the lab PC's router
//! asks every connection for a user and password; the launcher hands the config to its nodes,
//! which may read only the streams the graph works on, and the recorder logs in with a config of
//! its own as the one user that reads everything; a second machine's router (here another
//! launcher on loopback) logs in as the archive and records the lab's streams; what the archive
//! publishes never reaches the lab; a wrong password, or a user with no rights, gets nothing.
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
    recorder_and_replay_of(out, None, "recordings/lab-walk.mcap", replay_args)
}

/// A recorder (logging in with `recorder_config`, else the router's config) and a looped replay
/// of `recording` (a path in the repository).
fn recorder_and_replay_of(
    out: &std::path::Path,
    recorder_config: Option<&std::path::Path>,
    recording: &str,
    replay_args: &str,
) -> String {
    let login = recorder_config
        .map(|c| format!("    zenoh_config: '{}'\n", c.display()))
        .unwrap_or_default();
    format!(
        "  - id: recorder\n    bin: gait-recorder\n{login}    params: {{ output: '{}' }}\n  - id: replay\n    bin: gait-replay\n    args: ['{}'{replay_args}]\n    params: {{ loop: true, wait-for-subscribers: 0 }}\n",
        out.display(),
        repo().join(recording).display()
    )
}

/// A client config that logs in as `user` with `password`.
fn login(dir: &std::path::Path, user: &str, password: &str) -> std::path::PathBuf {
    let path = dir.join(format!("{user}-login.json5"));
    std::fs::write(
        &path,
        format!("{{ transport: {{ auth: {{ usrpwd: {{ user: \"{user}\", password: \"{password}\" }} }} }} }}"),
    )
    .unwrap();
    path
}

/// The messages of the lab's session (device lb01) in the recordings a client wrote into `out`,
/// by topic.
fn lab_topics_received(out: &std::path::Path) -> std::collections::BTreeMap<String, usize> {
    let mut topics = std::collections::BTreeMap::new();
    for entry in std::fs::read_dir(out).into_iter().flatten().flatten() {
        if entry.path().extension().is_some_and(|x| x == "mcap") {
            for m in read_independently(&entry.path()) {
                if m.topic.starts_with("gait/lb01/") {
                    *topics.entry(m.topic).or_insert(0) += 1;
                }
            }
        }
    }
    topics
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
fn a_password_protected_lab_where_only_the_recorder_reads_everything() {
    let dir = tempfile::tempdir().unwrap();
    let (lab_port, archive_port) = (free_port(), free_port());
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
    let recorder_config = example_config(dir.path(), "recorder.json5", &[]);
    let archive_config = example_config(
        dir.path(),
        "archive.json5",
        &[(
            "tcp/192.168.1.10:7447",
            &format!("tcp/127.0.0.1:{lab_port}"),
        )],
    );
    let (lab_out, archive_out, graph_user_out, intruder_out, nobody_out) = (
        dir.path().join("lab"),
        dir.path().join("archive"),
        dir.path().join("graph-user"),
        dir.path().join("intruder"),
        dir.path().join("nobody"),
    );
    // The lab: its graph logs in with the config the launcher hands it, its recorder with its
    // own. The replay publishes a whole session: IMU, orientation, events, steps, strides, bouts.
    let lab = start_launch(&launch_file(
        dir.path(),
        &format!("tcp/127.0.0.1:{lab_port}"),
        &lab_config,
        "lb01",
        &recorder_and_replay_of(
            &lab_out,
            Some(&recorder_config),
            "recordings/demo-walk.mcap",
            ", '--all'",
        ),
    ));
    std::thread::sleep(Duration::from_secs(2));
    // The archive's machine records what it receives, and tries to publish a device of its own.
    let archive = start_launch(&launch_file(
        dir.path(),
        &format!("tcp/127.0.0.1:{archive_port}"),
        &archive_config,
        "lb09",
        &recorder_and_replay(&archive_out, ", '--remap', 'gait/lb01=gait/lb09'"),
    ));
    // A client with a wrong password.
    let wrong = dir.path().join("intruder.json5");
    let guess = std::fs::read_to_string(&archive_config)
        .unwrap()
        .replace("change-me-archive", "guess");
    std::fs::write(&wrong, guess).unwrap();
    let lab_endpoint = format!("tcp/127.0.0.1:{lab_port}");
    let intruder = record_for(&intruder_out, Some(&wrong), &lab_endpoint);
    // A user the router knows but gives no rights to.
    let nobody_config = login(dir.path(), "nobody", "change-me-nobody");
    let nobody = record_for(&nobody_out, Some(&nobody_config), &lab_endpoint);
    // Anyone with the graph's own login (every node of the lab has it) records what it can.
    let graph_user = record_for(&graph_user_out, Some(&lab_config), &lab_endpoint);
    std::thread::sleep(Duration::from_secs(10));
    terminate(&intruder);
    terminate(&nobody);
    interrupt(&graph_user);
    let intruder = intruder.wait_with_output().unwrap();
    let nobody = nobody.wait_with_output().unwrap();
    let graph_user = graph_user.wait_with_output().unwrap();
    let archive_log = text(&stop_launch(archive));
    let lab_log = text(&stop_launch(lab));

    // The lab's recorder reads everything.
    let lab_messages = read_independently(&only_recording(&lab_out));
    // (At 100 Hz the dense streams; the sparse ones, a few per second of walking, at all: how
    // many a loaded machine's replay gets through in the test's seconds varies.)
    for (topic, least) in [
        ("gait/lb01/imu/calibrated", 200),
        ("gait/lb01/orientation", 200),
        ("gait/lb01/tf", 200),
        ("gait/lb01/events", 1),
        ("gait/lb01/steps", 1),
        ("gait/lb01/strides", 1),
    ] {
        let n = on_topic(&lab_messages, topic).len();
        assert!(n >= least, "the lab recorded {topic}: {n}\n{lab_log}");
    }
    assert!(
        on_topic(&lab_messages, "gait/lb09/imu/calibrated").is_empty(),
        "the archive published into the lab"
    );
    // So does the archive's machine.
    let archive_messages = read_independently(&only_recording(&archive_out));
    let watched = on_topic(&archive_messages, "gait/lb01/imu/calibrated").len();
    let steps = on_topic(&archive_messages, "gait/lb01/steps").len();
    assert!(
        watched > 200 && steps > 0,
        "the archive recorded the lab's streams: {watched} samples, {steps} steps\n{archive_log}"
    );
    // Its own replay is there: it published, the lab's router kept it out.
    assert!(!on_topic(&archive_messages, "gait/lb09/imu/calibrated").is_empty());
    // The graph's login reads only the streams the graph works on: not a step, stride or bout.
    let graph_read = lab_topics_received(&graph_user_out);
    let said = text(&graph_user);
    assert!(
        graph_read
            .get("gait/lb01/imu/calibrated")
            .copied()
            .unwrap_or(0)
            > 200
            && graph_read
                .get("gait/lb01/orientation")
                .copied()
                .unwrap_or(0)
                > 200,
        "the graph's login received its inputs: {graph_read:?}\n{said}"
    );
    for topic in ["steps", "strides", "bouts", "tf", "device"] {
        assert!(
            !graph_read.contains_key(&format!("gait/lb01/{topic}")),
            "the graph's login received {topic}: {graph_read:?}"
        );
    }
    // The intruder got nothing: no recording with a message of the lab.
    let intruder_text = text(&intruder);
    assert_eq!(lab_samples_received(&intruder_out), 0, "{intruder_text}");
    assert!(!intruder_text.contains("panicked"), "{intruder_text}");
    // Refused, it backs off (50 ms doubling to 4 s: 8 attempts in 10 s; every 0.5 s it was 20).
    let refusals = intruder_text.matches("ERROR").count();
    assert!(
        (1..=10).contains(&refusals),
        "{refusals} refusals in 10 s:\n{intruder_text}"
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
    // (Its own recorder's status it hears from itself, without the router.)
    let heard = lab_topics_received(&nobody_out);
    assert!(
        heard.keys().all(|t| t == "gait/lb01/status/recorder"),
        "{heard:?}\n{nobody_text}"
    );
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
