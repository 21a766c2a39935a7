//! Helpers of the end-to-end tests: the workspace's executables, free loopback ports, launch
//! files in temporary directories, and an independent reader of recordings that decodes every
//! message with the schema embedded in the file only (as Foxglove does).
use std::collections::BTreeMap;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use prost_reflect::{DescriptorPool, DynamicMessage};

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Path of a workspace executable (`cargo build --bins` puts them beside the test binaries).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target directory");
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} is missing: the end-to-end tests run the real executables; build them first with `cargo build --workspace --bins --tests`",
        path.display()
    );
    path
}

/// A TCP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

/// Runs `gait ARGS` to completion.
pub fn gait(args: &[&str]) -> Output {
    Command::new(bin("gait"))
        .args(args)
        .current_dir(repo())
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("running gait")
}

pub fn text(output: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// Asserts that a command failed cleanly: non-zero exit, an `error:` line, no panic.
pub fn assert_clean_failure(output: &Output, expected: &str) {
    let all = text(output);
    assert!(
        !output.status.success(),
        "expected a failure, got success:\n{all}"
    );
    assert!(!all.contains("panicked"), "panic:\n{all}");
    assert!(all.contains("error:"), "no error message:\n{all}");
    assert!(all.contains(expected), "expected `{expected}` in:\n{all}");
}

/// One message as an independent reader sees it.
#[derive(Debug, Clone)]
pub struct DecodedMessage {
    pub topic: String,
    pub schema: String,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
    pub message: DynamicMessage,
}

/// Reads a finished recording with the `mcap` crate and decodes every message with the
/// FileDescriptorSet embedded in its channel's schema record, nothing else.
pub fn read_independently(path: &Path) -> Vec<DecodedMessage> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let summary = mcap::Summary::read(&bytes)
        .expect("summary readable")
        .expect("the recording has a summary (it was finished)");
    assert!(!summary.chunk_indexes.is_empty(), "chunked file");
    let mut pools: BTreeMap<u16, DescriptorPool> = BTreeMap::new();
    for (id, schema) in &summary.schemas {
        assert_eq!(schema.encoding, "protobuf");
        pools.insert(
            *id,
            DescriptorPool::decode(schema.data.as_ref()).expect("embedded FileDescriptorSet"),
        );
    }
    let mut out = Vec::new();
    for message in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = message.expect("message readable");
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        let descriptor = pools[&schema.id]
            .get_message_by_name(&schema.name)
            .unwrap_or_else(|| panic!("{} not in its own schema", schema.name));
        let decoded = DynamicMessage::decode(descriptor, m.data.as_ref()).unwrap_or_else(|e| {
            panic!(
                "{} on {} does not decode: {e}",
                schema.name, m.channel.topic
            )
        });
        out.push(DecodedMessage {
            topic: m.channel.topic.clone(),
            schema: schema.name.clone(),
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: m.data.into_owned(),
            message: decoded,
        });
    }
    out
}

/// Messages of one topic, in file order.
pub fn on_topic<'a>(messages: &'a [DecodedMessage], topic: &str) -> Vec<&'a DecodedMessage> {
    messages.iter().filter(|m| m.topic == topic).collect()
}

/// Runs `tests/e2e/check_mcap.py` (Python `mcap` + `mcap-protobuf-support`) on a recording
/// when `GAIT_E2E_PYTHON` names an interpreter that has them (CI sets it); returns its
/// per-topic counts, or `None` when skipped.
pub fn python_counts(path: &Path) -> Option<BTreeMap<String, u64>> {
    let Some(python) = std::env::var_os("GAIT_E2E_PYTHON") else {
        skipped("the Python MCAP reader check: set GAIT_E2E_PYTHON (CI does)");
        return None;
    };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("check_mcap.py");
    let output = Command::new(python)
        .arg(script)
        .arg(path)
        .output()
        .expect("running the Python checker");
    assert!(
        output.status.success(),
        "Python reader failed:\n{}",
        text(&output)
    );
    Some(serde_json::from_slice(&output.stdout).expect("checker prints JSON counts"))
}

/// The interpreter `GAIT_E2E_PYTHON` names when it imports `modules` (`"numpy, scipy"`), else
/// `None`.
pub fn python_with(modules: &str) -> Option<std::ffi::OsString> {
    let python = std::env::var_os("GAIT_E2E_PYTHON")?;
    let ok = Command::new(&python)
        .args(["-c", &format!("import {modules}")])
        .status()
        .is_ok_and(|s| s.success());
    ok.then_some(python)
}

/// A launch file in `dir` with the router on `port`.
pub fn write_launch(dir: &Path, port: u16, nodes: &str) -> PathBuf {
    let path = dir.join("test.yaml");
    let text = format!(
        "name: e2e\ndevice: lb01\nrouter:\n  listen: [tcp/127.0.0.1:{port}]\nnodes:\n{nodes}"
    );
    std::fs::write(&path, text).expect("writing the launch file");
    path
}

/// A launch file in `dir` with the recorder (to `recording`) and the serial bridge on `port`;
/// `extra` adds bridge parameters (`, legacy: true`).
pub fn bridge_launch(dir: &Path, port: &Path, recording: &Path, extra: &str) -> PathBuf {
    write_launch(
        dir,
        free_port(),
        &format!(
            "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n  - id: serial-bridge\n    bin: gait-serial-bridge\n    params: {{ port: '{}', max-retry-s: 0.2{extra} }}\n",
            recording.display(),
            port.display()
        ),
    )
}

/// Writes a calibration file (`gait calibrate`'s format) of an ideal unit but for an
/// accelerometer bias `acc_bias` (m/s², sensor axes), for the calibrator node.
pub fn write_calibration(path: &Path, acc_bias: [f64; 3]) {
    let [x, y, z] = acc_bias;
    let text = format!(
        r#"{{"format":"gait-calibration/1","method":"by hand","model":"calibrated = matrix * (raw - bias)","gravity_mps2":9.81,"sampling_rate_hz":238.0,"poses":12,"pose_spread":1.0,"accelerometer":{{"matrix":[[1,0,0],[0,1,0],[0,0,1]],"bias":[{x:?},{y:?},{z:?}],"residual_rms":0.0,"converged":true}},"gyroscope":{{"matrix":[[1,0,0],[0,1,0],[0,0,1]],"bias":[0,0,0],"residual_rms":0.0,"converged":true}},"verdict":"ok","warnings":[]}}"#
    );
    std::fs::write(path, text).expect("writing the calibration file");
}

/// The raw samples and the serial bridge's last status in a recording of `bridge_launch`.
pub fn bridged_samples(
    recording: &Path,
) -> (Vec<gait_schemas::v1::ImuRaw>, gait_schemas::v1::NodeStatus) {
    use prost::Message;
    let rec = gait_io::Recording::open(recording).expect("opening the recording");
    let mut imu = Vec::new();
    let mut status = gait_schemas::v1::NodeStatus::default();
    for m in rec.messages().expect("reading the recording") {
        match m.topic.as_str() {
            "gait/lb01/imu/raw" => {
                imu.push(gait_schemas::v1::ImuRaw::decode(m.data.as_slice()).expect("an ImuRaw"))
            }
            "gait/lb01/status/serial-bridge" => {
                status =
                    gait_schemas::v1::NodeStatus::decode(m.data.as_slice()).expect("a NodeStatus")
            }
            _ => {}
        }
    }
    (imu, status)
}

/// The single recording the recorder wrote into `dir`.
pub fn only_recording(dir: &Path) -> PathBuf {
    let found: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("output directory")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    assert_eq!(
        found.len(),
        1,
        "expected one recording in {}: {found:?}",
        dir.display()
    );
    found[0].clone()
}

/// Sends SIGINT (Ctrl-C) to a child process, e.g. a launcher, so it stops its graph in order.
pub fn interrupt(child: &std::process::Child) {
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .expect("sending SIGINT");
}

/// Starts `gait launch FILE` in the background (output captured).
pub fn start_launch(launch: &Path) -> std::process::Child {
    Command::new(bin("gait"))
        .args(["launch", &launch.to_string_lossy()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starting gait launch")
}

/// Ctrl-C to a launch started with [`start_launch`]; waits for it and checks it ended cleanly.
pub fn stop_launch(launcher: std::process::Child) -> Output {
    interrupt(&launcher);
    let out = launcher
        .wait_with_output()
        .expect("waiting for gait launch");
    assert!(out.status.success(), "launch failed:\n{}", text(&out));
    out
}

/// A file or folder of the project's reference data, or SKIPPED; `skipped` for any other
/// part that cannot run here (both fail in CI): [`gait_testdata`].
pub use gait_testdata::{shared_data, skipped};

/// Runs an evaluation command (`gait analyze-eval`, `gait orientation-eval`) over a folder of the
/// project's reference data and returns its JSON; `None` (and a SKIPPED line) when the folder is
/// absent, as on a user's fresh clone.
pub fn evaluation_json(command: &str, data: &str) -> Option<serde_json::Value> {
    Some(evaluation_json_of(command, &shared_data(data)?))
}

/// Runs an evaluation command over any folder and returns its JSON.
pub fn evaluation_json_of(command: &str, data: &Path) -> serde_json::Value {
    let dir = tempfile::tempdir().expect("temporary directory");
    let json = dir.path().join("eval.json");
    let out = gait(&[
        command,
        &data.to_string_lossy(),
        "--json",
        &json.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    eprintln!("{}", text(&out));
    serde_json::from_slice(&std::fs::read(&json).expect("evaluation JSON")).expect("valid JSON")
}

/// A `*.reference.json` of the reference data; Python's json wrote NaN for a missing value, which
/// strict JSON has no word for.
pub fn reference_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text.replace(": NaN", ": null")).expect("valid JSON")
}

/// The bundled walk (`recordings/lab-walk.imu.csv`) with each row's accelerometer and gyroscope
/// vectors passed through `f`, written to `path` (a tilted mounting, other units, …).
pub fn lab_walk_csv_mapped(
    path: &Path,
    f: impl Fn([f64; 3], [f64; 3]) -> ([f64; 3], [f64; 3]),
) -> PathBuf {
    csv_mapped(&repo().join("recordings/lab-walk.imu.csv"), path, f)
}

/// A numeric CSV's header line and rows.
pub fn csv_rows(source: &Path) -> (String, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(source)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", source.display()));
    let mut lines = text.lines();
    let header = lines.next().expect("a header").to_owned();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().expect("a number")).collect())
        .collect();
    (header, rows)
}

/// An IMU CSV (`t_s`, 3 accelerometer, 3 gyroscope columns) with each row's vectors passed
/// through `f`, written to `path`.
pub fn csv_mapped(
    source: &Path,
    path: &Path,
    f: impl Fn([f64; 3], [f64; 3]) -> ([f64; 3], [f64; 3]),
) -> PathBuf {
    let (header, rows) = csv_rows(source);
    let mut out = format!("{header}\n");
    for v in rows {
        let (acc, gyr) = f([v[1], v[2], v[3]], [v[4], v[5], v[6]]);
        out += &format!(
            "{},{},{},{},{},{},{}\n",
            v[0], acc[0], acc[1], acc[2], gyr[0], gyr[1], gyr[2]
        );
    }
    std::fs::write(path, out).expect("writing the CSV");
    path.to_path_buf()
}

/// An IMU CSV (`t_s`, 3 accelerometer, 3 gyroscope columns, evenly sampled) walked `factor`
/// times slower along the same path, at the same sampling rate, written to `path`: the
/// kinematic acceleration (each accelerometer column less its Gaussian low-pass of σ = 0.5 s,
/// which keeps gravity and posture) scales by 1 / factor², the angular velocity by 1 / factor.
/// The steps are as long as before and the cadence `factor` times lower (a first-order model:
/// the tilt's oscillation in the low-pass is not rescaled).
pub fn csv_slowed(source: &Path, path: &Path, factor: f64) -> PathBuf {
    let (header, rows) = csv_rows(source);
    let n = rows.len();
    let dt = (rows[n - 1][0] - rows[0][0]) / (n - 1) as f64;
    // Smoothed here, not with the detector's own Gaussian: the test's input must not depend on
    // the code under test.
    let sigma = 0.5 / dt;
    let half = (4.0 * sigma).ceil() as isize;
    let mut scaled = rows.clone();
    for col in 1..=3 {
        for (i, row) in scaled.iter_mut().enumerate() {
            let (mut sum, mut weight) = (0.0, 0.0);
            for k in -half..=half {
                let j = i as isize + k;
                if (0..n as isize).contains(&j) {
                    let w = (-((k * k) as f64) / (2.0 * sigma * sigma)).exp();
                    sum += w * rows[j as usize][col];
                    weight += w;
                }
            }
            let low = sum / weight;
            row[col] = low + (rows[i][col] - low) / (factor * factor);
        }
    }
    for row in scaled.iter_mut() {
        for v in &mut row[4..=6] {
            *v /= factor;
        }
    }
    let mut out = format!("{header}\n");
    let samples = (((n - 1) as f64) * factor).floor() as usize + 1;
    for k in 0..samples {
        // Sample k of the slowed walk is the original's at k / factor (linear interpolation).
        let x = k as f64 / factor;
        let i = (x.floor() as usize).min(n - 2);
        let w = x - i as f64;
        let v: Vec<String> = (1..=6)
            .map(|c| format!("{}", scaled[i][c] + w * (scaled[i + 1][c] - scaled[i][c])))
            .collect();
        out += &format!("{:.4},{}\n", k as f64 * dt, v.join(","));
    }
    std::fs::write(path, out).expect("writing the CSV");
    path.to_path_buf()
}

/// The child of `parent` whose executable name starts with `name` (the kernel keeps 15 bytes).
pub fn child_named(parent: u32, name: &str) -> Option<i32> {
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

/// `gait info FILE --json`, which must succeed.
pub fn info_json(path: &Path) -> serde_json::Value {
    let info = gait(&["info", &path.to_string_lossy(), "--json"]);
    assert!(info.status.success(), "{}", text(&info));
    serde_json::from_slice(&info.stdout).unwrap()
}

/// kill -9 of a process (a node, to see what its loss costs).
pub fn sigkill(pid: i32) {
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid),
        nix::sys::signal::Signal::SIGKILL,
    )
    .expect("sending SIGKILL");
}

/// The last status on `topic` (`gait/<device>/status/<node>`) in a recording's `messages`;
/// `log` (the launch's output) goes into the failure.
pub fn last_status(
    messages: &[DecodedMessage],
    topic: &str,
    log: &str,
) -> gait_schemas::v1::NodeStatus {
    use prost::Message;
    let found = on_topic(messages, topic);
    let m = found
        .last()
        .unwrap_or_else(|| panic!("no {topic} in the recording\n{log}"));
    gait_schemas::v1::NodeStatus::decode(m.data.as_slice()).expect("a NodeStatus")
}
