//! The backbone end to end, with the real executables: launcher + embedded router, recorder,
//! replay, import; checked by an independent reader of the resulting files.
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use gait_e2e::*;
use gait_io::{RecordingWriter, WriterOptions};
use gait_schemas::Stamped;
use gait_schemas::v1::ImuRaw;
use prost::Message;

const WALK: &str = "recordings/lab-walk.mcap";
const WALK_TOPIC: &str = "gait/lb01/imu/calibrated";

fn replay_launch(
    dir: &Path,
    file: &Path,
    extra_params: &str,
) -> (std::path::PathBuf, std::path::PathBuf) {
    let out = dir.join("out");
    let launch = write_launch(
        dir,
        free_port(),
        &format!(
            "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}', meta: protocol=e2e, unit-meta: 'lb01:subject=S018' }}\n  - id: replay\n    bin: gait-replay\n    args: ['{}']\n    params: {{ {extra_params} }}\n    on_exit: shutdown\n",
            out.display(),
            file.display()
        ),
    );
    (launch, out)
}

fn launch_ok(launch: &Path) -> String {
    let output = gait(&["launch", &launch.to_string_lossy()]);
    let all = text(&output);
    assert!(output.status.success(), "launch failed:\n{all}");
    assert!(!all.contains("panicked"), "{all}");
    all
}

#[test]
fn replayed_walk_is_recorded_completely_and_decodes_with_embedded_schemas() {
    let dir = tempfile::tempdir().unwrap();
    let walk = repo().join(WALK);
    let (launch, out) = replay_launch(dir.path(), &walk, "rate: 0");
    launch_ok(&launch);
    let recording = only_recording(&out);

    let original = read_independently(&walk);
    let recorded = read_independently(&recording);
    let imu = on_topic(&recorded, WALK_TOPIC);
    assert_eq!(imu.len(), original.len(), "every replayed message recorded");
    for (a, b) in original.iter().zip(&imu) {
        assert_eq!(a.data, b.data, "payload bytes unchanged");
    }
    assert!(
        recorded
            .iter()
            .all(|m| m.log_time > 0 && m.publish_time > 0)
    );
    // log_time is a receive time on the wall clock of this run, not the recording's.
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    assert!(imu.iter().all(|m| now - m.log_time < 600_000_000_000));
    assert!(
        recorded
            .iter()
            .any(|m| m.topic == "gait/lb01/status/replay")
    );
    assert!(recorded.iter().any(|m| m.schema == "gait.v1.NodeStatus"));

    let meta = gait_io::Recording::open(&recording)
        .unwrap()
        .metadata()
        .unwrap();
    assert!(!meta["session"]["session_id"].is_empty());
    assert_eq!(meta["session"]["protocol"], "e2e");
    assert!(meta["launch"]["text"].contains("gait-replay"));
    assert_eq!(meta["software"]["name"], "gait-lab");
    // The unit's own metadata, and the catalogue's session of the unit carries it.
    assert_eq!(meta["session/lb01"]["subject"], "S018");
    let listed = gait(&["sessions", &out.to_string_lossy(), "--json"]);
    let listed: serde_json::Value = serde_json::from_slice(&listed.stdout).unwrap();
    assert_eq!(
        (listed[0]["device"].as_str(), listed[0]["subject"].as_str()),
        (Some("lb01"), Some("S018")),
        "{listed}"
    );
    assert_eq!(listed[0]["missing_messages"], 0, "{listed}");

    if let Some(counts) = python_counts(&recording) {
        assert_eq!(counts[WALK_TOPIC], original.len() as u64);
    }
    let info = gait(&["info", &recording.to_string_lossy()]);
    assert!(info.status.success(), "{}", text(&info));
    // Complete by the publishers' own numbering too: no message missing, no stream restarted.
    let info = gait(&["info", &recording.to_string_lossy(), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let topics = info["topics"].as_object().unwrap();
    assert!(topics.contains_key(WALK_TOPIC), "{info}");
    for (topic, t) in topics {
        assert_eq!(
            (&t["missing_messages"], &t["publisher_restarts"]),
            (&0.into(), &0.into()),
            "{topic}: {t}"
        );
    }
}

#[test]
fn replay_at_rate_0_and_rate_1_gives_identical_messages() {
    let walk = repo().join(WALK);
    let mut runs = Vec::new();
    for rate in ["0", "1"] {
        let dir = tempfile::tempdir().unwrap();
        let (launch, out) = replay_launch(
            dir.path(),
            &walk,
            &format!("rate: {rate}, start: 2, duration: 3"),
        );
        let started = Instant::now();
        launch_ok(&launch);
        let took = started.elapsed();
        if rate == "1" {
            assert!(
                took >= Duration::from_secs(3),
                "rate 1 keeps the original timing ({took:?})"
            );
        }
        let messages = read_independently(&only_recording(&out));
        let data: Vec<Vec<u8>> = on_topic(&messages, WALK_TOPIC)
            .iter()
            .map(|m| m.data.clone())
            .collect();
        runs.push(data);
    }
    assert_eq!(runs[0].len(), 300, "3 s of a 100 Hz recording");
    assert_eq!(runs[0], runs[1]);
}

fn imu_raw(seq: u64, t_ns: u64) -> Vec<u8> {
    let mut m = ImuRaw {
        device_counter: seq as u32,
        device_counter_unwrapped: seq,
        acc_x: (seq % 4096) as i32 - 2048,
        acc_y: 17,
        acc_z: 4096,
        gyr_x: -3,
        gyr_y: 250,
        gyr_z: (seq % 100) as i32,
        acc_range_g: 8.0,
        gyr_range_dps: 500.0,
        odr_hz: 238.0,
        acc_mps2_per_count: 0.000244 * 9.80665,
        gyr_radps_per_count: 0.0175f64.to_radians(),
        ..Default::default()
    };
    let h = m.header_mut();
    h.seq = seq;
    h.device_id = "lb01".into();
    h.frame_id = "imu".into();
    h.stamp = Some(gait_schemas::time::timestamp_from_ns(t_ns));
    m.encode_to_vec()
}

#[test]
fn one_million_messages_replayed_at_full_speed_are_all_recorded() {
    const N: u64 = 1_000_000;
    let dir = tempfile::tempdir().unwrap();
    let source = dir.path().join("million.mcap");
    let mut writer = RecordingWriter::create(&source, &WriterOptions::default()).unwrap();
    let t0 = 1_700_000_000_000_000_000u64;
    for i in 0..N {
        let t = t0 + i * 1_000_000_000 / 238;
        writer
            .write(
                "gait/lb01/imu/raw",
                "gait.v1.ImuRaw",
                i as u32,
                t,
                t,
                &imu_raw(i, t),
            )
            .unwrap();
    }
    writer.finish().unwrap();

    let (launch, out) = replay_launch(dir.path(), &source, "rate: 0");
    let started = Instant::now();
    launch_ok(&launch);
    eprintln!(
        "1M messages replayed and recorded in {:?}",
        started.elapsed()
    );
    let recording = only_recording(&out);
    let bytes = std::fs::read(&recording).unwrap();
    let mut expected_seq = 0u32;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "gait/lb01/imu/raw" {
            continue;
        }
        assert_eq!(m.sequence, expected_seq, "no message lost or reordered");
        assert!(m.log_time > 0);
        expected_seq += 1;
    }
    assert_eq!(expected_seq as u64, N);
}

#[test]
fn killed_recorder_leaves_everything_up_to_its_last_flush() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    // The launcher runs the router and a replay that loops; the recorder is run (and killed) here.
    let launch = write_launch(
        dir.path(),
        port,
        &format!(
            "  - id: replay\n    bin: gait-replay\n    args: ['{}']\n    params: {{ rate: 1, loop: true, wait-for-subscribers: 30 }}\n",
            repo().join(WALK).display()
        ),
    );
    let mut launcher = Command::new(bin("gait"))
        .args(["launch", &launch.to_string_lossy()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let out = dir.path().join("killed.mcap");
    let mut recorder = Command::new(bin("gait-recorder"))
        .args(["--connect", &format!("tcp/127.0.0.1:{port}"), "--output"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(5));
    let killed_at = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    recorder.kill().unwrap(); // SIGKILL
    recorder.wait().unwrap();
    interrupt(&launcher);
    launcher.wait().unwrap();

    assert!(
        !out.exists(),
        "a killed recorder never leaves a file that looks complete"
    );
    let part = gait_io::part_path(&out);
    assert!(part.exists());
    let recovered = dir.path().join("recovered.mcap");
    let r = gait(&[
        "recover",
        &part.to_string_lossy(),
        "-o",
        &recovered.to_string_lossy(),
    ]);
    assert!(r.status.success(), "{}", text(&r));
    let messages = read_independently(&recovered);
    let imu = on_topic(&messages, WALK_TOPIC);
    assert!(!imu.is_empty());
    // Contiguous from the first message received, and reaching to within 1 s of the kill.
    let last = imu.last().unwrap().log_time;
    assert!(
        killed_at - last < 1_000_000_000,
        "last recovered message {} ms before the kill",
        (killed_at - last) / 1_000_000
    );
    let seqs: Vec<u64> = imu
        .iter()
        .map(|m| {
            gait_schemas::v1::HeaderOnly::decode(m.data.as_slice())
                .unwrap()
                .header
                .unwrap()
                .seq
        })
        .collect();
    for pair in seqs.windows(2) {
        assert!(
            pair[1] == pair[0] + 1 || pair[1] == 0,
            "gap in recovered data: {pair:?}"
        );
    }
    let meta = gait_io::Recording::open(&recovered)
        .unwrap()
        .metadata()
        .unwrap();
    assert!(
        meta.contains_key("session"),
        "metadata written at start survives the kill"
    );
}

#[test]
fn messages_of_unknown_schema_are_counted_and_reported_not_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let source = dir.path().join("mixed.mcap");
    {
        // A file from elsewhere: one channel of ours, one of a schema this build does not know.
        let file = std::io::BufWriter::new(std::fs::File::create(&source).unwrap());
        let mut w = mcap::Writer::new(file).unwrap();
        let ours = w
            .add_schema(
                "gait.v1.ImuRaw",
                "protobuf",
                &gait_schemas::schema_for("gait.v1.ImuRaw").unwrap(),
            )
            .unwrap();
        let theirs = w.add_schema("acme.Secret", "protobuf", b"").unwrap();
        let a = w
            .add_channel(ours, "gait/lb01/imu/raw", "protobuf", &Default::default())
            .unwrap();
        let b = w
            .add_channel(theirs, "gait/lb01/acme", "protobuf", &Default::default())
            .unwrap();
        for i in 0..50u64 {
            let t = 1_700_000_000_000_000_000 + i * 10_000_000;
            for (channel, data) in [(a, imu_raw(i, t)), (b, vec![1, 2, 3])] {
                w.write_to_known_channel(
                    &mcap::records::MessageHeader {
                        channel_id: channel,
                        sequence: i as u32,
                        log_time: t,
                        publish_time: t,
                    },
                    &data,
                )
                .unwrap();
            }
        }
        w.finish().unwrap();
    }
    let (launch, out) = replay_launch(dir.path(), &source, "rate: 0, all: true");
    let log = launch_ok(&launch);
    assert!(log.contains("skipped 50 messages: unknown_schema"), "{log}");
    let recorded = read_independently(&only_recording(&out));
    assert_eq!(on_topic(&recorded, "gait/lb01/imu/raw").len(), 50);
    assert!(on_topic(&recorded, "gait/lb01/acme").is_empty());
}

#[test]
fn live_import_publishes_what_the_file_import_writes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let csv = repo().join("recordings/lab-walk.imu.csv");
    let launch = write_launch(
        dir.path(),
        free_port(),
        &format!(
            "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n  - id: import\n    bin: gait\n    args: [import, '{}', --publish]\n    params: {{ axes: 'x=up,y=right,z=forward', rate: 0, start-time: '2024-01-01T10:00:00Z' }}\n    wait_ready: false\n    on_exit: shutdown\n",
            out.display(),
            csv.display()
        ),
    );
    launch_ok(&launch);
    let live = read_independently(&only_recording(&out));
    let file = read_independently(&repo().join(WALK));
    let live: Vec<_> = on_topic(&live, WALK_TOPIC)
        .iter()
        .map(|m| m.data.clone())
        .collect();
    let file: Vec<_> = file.iter().map(|m| m.data.clone()).collect();
    assert_eq!(live, file, "same bytes live and offline");
}
