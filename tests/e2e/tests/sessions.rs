//! `gait sessions`: the catalogue follows the files (added, changed, removed), filters by
//! subject, protocol and day, and refuses identifying subject values at recording time.
use std::collections::BTreeMap;
use std::path::Path;

use gait_e2e::*;
use gait_io::{RecordingWriter, WriterOptions};

fn recording(path: &Path, session: &[(&str, &str)]) {
    let mut w = RecordingWriter::create(path, &WriterOptions::default()).unwrap();
    let meta: BTreeMap<String, String> = session
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    w.write_metadata("session", meta).unwrap();
    for i in 0..10u64 {
        w.write(
            "gait/lb01/imu/calibrated",
            "gait.v1.ImuCalibrated",
            i as u32,
            1_700_000_000_000_000_000 + i * 10_000_000,
            1_700_000_000_000_000_000 + i * 10_000_000,
            &[],
        )
        .unwrap();
    }
    w.finish().unwrap();
}

fn sessions(dir: &Path, extra: &[&str]) -> serde_json::Value {
    let d = dir.to_string_lossy();
    let mut args = vec!["sessions", &d, "--json"];
    args.extend_from_slice(extra);
    let out = gait(&args);
    assert!(out.status.success(), "{}", text(&out));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn the_catalogue_follows_the_files() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("2024")).unwrap();
    recording(
        &dir.path().join("2024/a.mcap"),
        &[
            ("subject", "S017"),
            ("protocol", "10MWT"),
            ("start_time", "2024-03-01T10:00:00+00:00"),
            ("device_id", "lb01"),
        ],
    );
    recording(
        &dir.path().join("b.mcap"),
        &[
            ("subject", "S018"),
            ("protocol", "TUG"),
            ("start_time", "2024-05-02T09:00:00+00:00"),
            ("device_id", "lb02"),
        ],
    );
    assert_eq!(sessions(dir.path(), &[]).as_array().unwrap().len(), 2);
    let s017 = sessions(dir.path(), &["--subject", "S017"]);
    assert_eq!(s017.as_array().unwrap().len(), 1);
    assert_eq!(s017[0]["file"], "2024/a.mcap");
    assert_eq!(
        sessions(dir.path(), &["--protocol", "TUG"])[0]["subject"],
        "S018"
    );
    assert_eq!(
        sessions(dir.path(), &["--since", "2024-04-01"])
            .as_array()
            .unwrap()
            .len(),
        1
    );
    assert_eq!(
        sessions(dir.path(), &["--until", "2024-03-01"])
            .as_array()
            .unwrap()
            .len(),
        1
    );
    // The files are the truth: a removed file leaves the catalogue, a rewritten one is read again.
    std::fs::remove_file(dir.path().join("b.mcap")).unwrap();
    std::fs::remove_file(dir.path().join("2024/a.mcap")).unwrap();
    recording(
        &dir.path().join("2024/a.mcap"),
        &[
            ("subject", "S099"),
            ("protocol", "10MWT"),
            ("start_time", "2024-03-01T10:00:00+00:00"),
        ],
    );
    let now = sessions(dir.path(), &[]);
    assert_eq!(now.as_array().unwrap().len(), 1);
    assert_eq!(now[0]["subject"], "S099");
    // Deleting the index loses nothing.
    std::fs::remove_file(dir.path().join(".gait-catalogue.sqlite")).unwrap();
    assert_eq!(sessions(dir.path(), &[]).as_array().unwrap().len(), 1);
    // A table for people, and an unfinished file reported rather than hidden.
    std::fs::write(dir.path().join("broken.mcap"), b"not an mcap").unwrap();
    let out = gait(&["sessions", &dir.path().to_string_lossy()]);
    let all = text(&out);
    assert!(
        out.status.success() && all.contains("S099") && all.contains("not catalogued: broken.mcap"),
        "{all}"
    );
    assert_clean_failure(
        &gait(&[
            "sessions",
            &dir.path().to_string_lossy(),
            "--since",
            "March",
        ]),
        "YYYY-MM-DD",
    );
}

#[test]
fn a_name_is_not_a_subject_code() {
    assert_clean_failure(
        &gait(&["record", "--meta", "subject=Ana Lopez"]),
        "not an opaque code",
    );
    assert_clean_failure(
        &gait(&["record", "--meta", "patient_name=Ana"]),
        "would identify a patient",
    );
}

/// A lab's one recording of several units (one recorder for the lab, `device:` per bridge) is
/// one session per unit, each found by its device with its own counts; an index of the older
/// layout (a row per file) is rebuilt, not refused.
#[test]
fn a_lab_recording_is_a_session_per_unit() {
    let dir = tempfile::tempdir().unwrap();
    // The older layout, as an earlier version left it.
    std::fs::write(dir.path().join(".gait-catalogue.sqlite"), b"").unwrap();
    let old = std::process::Command::new("python3")
        .arg("-c")
        .arg(format!(
            "import sqlite3; db = sqlite3.connect({:?}); db.execute('CREATE TABLE recordings (file TEXT PRIMARY KEY, size INTEGER NOT NULL)'); db.commit()",
            dir.path().join(".gait-catalogue.sqlite").to_string_lossy()
        ))
        .status()
        .unwrap();
    assert!(old.success());
    let mut w =
        RecordingWriter::create(&dir.path().join("lab.mcap"), &WriterOptions::default()).unwrap();
    let meta: BTreeMap<String, String> = [
        ("device_id", "lab"),
        ("protocol", "10MWT"),
        ("start_time", "2024-03-01T10:00:00+00:00"),
    ]
    .iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect();
    w.write_metadata("session", meta).unwrap();
    // One recorder for the lab, each patient's subject given per unit (`--unit-meta`).
    let lb02_meta: BTreeMap<String, String> = [("subject", "S018"), ("leg_length_m", "0.91")]
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    w.write_metadata("session/lb02", lb02_meta).unwrap();
    let t0 = 1_700_000_000_000_000_000u64;
    for (unit, samples, steps) in [("lb01", 10u64, 0u64), ("lb02", 20, 3), ("lb03", 5, 1)] {
        for i in 0..samples {
            let t = t0 + i * 10_000_000;
            let topic = format!("gait/{unit}/imu/calibrated");
            w.write(&topic, "gait.v1.ImuCalibrated", i as u32, t, t, &[])
                .unwrap();
        }
        for i in 0..steps {
            let t = t0 + i * 500_000_000;
            let topic = format!("gait/{unit}/steps");
            w.write(&topic, "gait.v1.Step", i as u32, t, t, &[])
                .unwrap();
        }
    }
    w.write(
        "gait/lab/status/launcher",
        "gait.v1.NodeStatus",
        0,
        t0,
        t0,
        &[],
    )
    .unwrap();
    w.finish().unwrap();
    let all = sessions(dir.path(), &[]);
    let rows = all.as_array().unwrap();
    let units: Vec<(&str, u64, u64, u64)> = rows
        .iter()
        .map(|r| {
            (
                r["device"].as_str().unwrap(),
                r["messages"].as_u64().unwrap(),
                r["steps"].as_u64().unwrap(),
                r["units_in_file"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        units,
        [("lb01", 10, 0, 3), ("lb02", 23, 3, 3), ("lb03", 6, 1, 3)],
        "{all}"
    );
    assert!(
        rows.iter()
            .all(|r| r["file"] == "lab.mcap" && r["protocol"] == "10MWT")
    );
    let lb02 = sessions(dir.path(), &["--device", "lb02"]);
    assert_eq!(lb02.as_array().unwrap().len(), 1);
    assert_eq!(lb02[0]["steps"], 3);
    assert_eq!(
        (
            lb02[0]["subject"].as_str(),
            lb02[0]["leg_length_m"].as_f64()
        ),
        (Some("S018"), Some(0.91))
    );
    // The unit's subject is its own: the file's other units have none, and the subject finds it.
    assert!(
        rows.iter()
            .filter(|r| r["device"] != "lb02")
            .all(|r| r["subject"] == "" && r["leg_length_m"].is_null()),
        "{all}"
    );
    let s018 = sessions(dir.path(), &["--subject", "S018"]);
    assert_eq!(s018.as_array().unwrap().len(), 1, "{s018}");
    assert_eq!(s018[0]["device"], "lb02");
    // The file's own device names no unit's session.
    assert!(
        sessions(dir.path(), &["--device", "lab"])
            .as_array()
            .unwrap()
            .is_empty()
    );
    // A one-unit recording stays one session under its session's device.
    recording(&dir.path().join("one.mcap"), &[("device_id", "lb07")]);
    let one = sessions(dir.path(), &["--device", "lb07"]);
    assert_eq!(one.as_array().unwrap().len(), 1, "{one}");
    assert_eq!(
        (
            one[0]["messages"].as_u64(),
            one[0]["units_in_file"].as_u64()
        ),
        (Some(10), Some(1))
    );
}
