//! `gait calibrate` end to end on synthetic move-and-hold sessions with known sensor errors.
use gait_calibration::fong::Triad;
use gait_calibration::session::{self, SensorErrors};
use gait_e2e::*;

fn truth() -> SensorErrors {
    let acc = Triad {
        matrix: [[1.04, -0.03, 0.02], [0.0, 0.97, -0.05], [0.0, 0.0, 1.03]],
        bias: [0.4, -0.7, 0.9],
    };
    let gyr = Triad {
        matrix: [
            [0.96, -0.02, 0.03],
            [0.01, 1.04, -0.04],
            [-0.02, 0.03, 1.02],
        ],
        bias: [0.05, -0.03, 0.02],
    };
    SensorErrors {
        acc,
        gyr,
        acc_noise_mps2: 0.02,
        gyr_noise_radps: 0.004,
    }
}

fn write_csv(path: &std::path::Path, s: &session::Session) {
    let mut text =
        String::from("t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n");
    for (i, (a, g)) in s.acc.iter().zip(&s.gyr).enumerate() {
        text.push_str(&format!(
            "{:.6},{:?},{:?},{:?},{:?},{:?},{:?}\n",
            i as f64 / s.fs,
            a[0],
            a[1],
            a[2],
            g[0],
            g[1],
            g[2]
        ));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn a_varied_session_is_calibrated_to_its_known_errors() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("session.imu.csv");
    let t = truth();
    write_csv(&csv, &session::generate(&t, 24, 2.5, 1.5, 238.0, 11));
    let out = dir.path().join("cal.json");
    let r = gait(&[
        "calibrate",
        &csv.to_string_lossy(),
        "-o",
        &out.to_string_lossy(),
    ]);
    assert!(r.status.success(), "{}", text(&r));
    let cal: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(cal["verdict"], "ok");
    assert_eq!(cal["poses"], 24);
    let get = |sensor: &str, field: &str, i: usize, j: Option<usize>| -> f64 {
        match j {
            Some(j) => cal[sensor][field][i][j].as_f64().unwrap(),
            None => cal[sensor][field][i].as_f64().unwrap(),
        }
    };
    for i in 0..3 {
        for j in 0..3 {
            assert!(
                (get("accelerometer", "matrix", i, Some(j)) - t.acc.matrix[i][j]).abs() < 0.0017
            );
            assert!((get("gyroscope", "matrix", i, Some(j)) - t.gyr.matrix[i][j]).abs() < 0.0017);
        }
        assert!(
            (get("accelerometer", "bias", i, None) - t.acc.bias[i]).abs() < 0.0196,
            "2 mg"
        );
        assert!((get("gyroscope", "bias", i, None) - t.gyr.bias[i]).abs() < 0.05f64.to_radians());
    }
}

#[test]
fn too_few_poses_are_rejected_with_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("short.imu.csv");
    write_csv(&csv, &session::generate(&truth(), 5, 2.5, 1.5, 238.0, 3));
    let out = dir.path().join("cal.json");
    assert_clean_failure(
        &gait(&[
            "calibrate",
            &csv.to_string_lossy(),
            "-o",
            &out.to_string_lossy(),
        ]),
        "static poses found",
    );
    assert!(!out.exists());
}

#[test]
fn the_calibrator_node_turns_raw_counts_into_calibrated_body_axes() {
    use gait_schemas::v1::ImuCalibrated;
    use prost::Message;
    use std::process::Command;
    let dir = tempfile::tempdir().unwrap();
    let tty = dir.path().join("tty");
    let recording = dir.path().join("cal.mcap");
    // A unit lying still, z up; mounted so that its z points forward and x up.
    let cal = dir.path().join("unit.json");
    write_calibration(&cal, [0.0, 0.0, 0.2]);
    let launch = write_launch(
        dir.path(),
        free_port(),
        &format!(
            "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n  - id: calibrator\n    bin: gait-calibrator\n    params: {{ calibration: '{}', axes: 'x=up,y=right,z=forward' }}\n  - id: serial-bridge\n    bin: gait-serial-bridge\n    params: {{ port: '{}', max-retry-s: 0.2 }}\n",
            recording.display(),
            cal.display(),
            tty.display()
        ),
    );
    let launcher = start_launch(&launch);
    let sim = Command::new(bin("gait"))
        .args(["sim", "--pty"])
        .arg(&tty)
        .args(["--duration", "6", "--source", "still"])
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", text(&sim));
    std::thread::sleep(std::time::Duration::from_secs(1));
    stop_launch(launcher);
    let messages = read_independently(&recording);
    let calibrated: Vec<ImuCalibrated> = on_topic(&messages, "gait/lb01/imu/calibrated")
        .iter()
        .map(|m| ImuCalibrated::decode(m.data.as_slice()).unwrap())
        .collect();
    let raw = on_topic(&messages, "gait/lb01/imu/raw").len();
    assert!(
        calibrated.len() > 238 * 3 && calibrated.len() == raw,
        "{} calibrated of {raw}",
        calibrated.len()
    );
    // Gravity on the sensor's z (forward here) minus the 0.2 m/s² bias: body x = 9.61.
    let mean_x = calibrated
        .iter()
        .map(|m| m.acc_mps2.unwrap().x)
        .sum::<f64>()
        / calibrated.len() as f64;
    assert!((mean_x - 9.6).abs() < 0.1, "{mean_x}");
    assert!(
        calibrated
            .iter()
            .all(|m| m.header.as_ref().unwrap().frame_id == "pelvis")
    );
    assert!(!on_topic(&messages, "gait/lb01/calibration").is_empty());
}

/// The whole path: the simulated unit performs a calibration session with known errors, the
/// bridge records its raw counts, `gait calibrate` recovers the errors from the recording.
#[test]
fn a_simulated_calibration_session_through_the_bridge_recovers_the_unit_errors() {
    use std::process::Command;
    let dir = tempfile::tempdir().unwrap();
    let tty = dir.path().join("tty");
    let recording = dir.path().join("session.mcap");
    let truth_path = dir.path().join("truth.json");
    let launch = write_launch(
        dir.path(),
        free_port(),
        &format!(
            "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n  - id: serial-bridge\n    bin: gait-serial-bridge\n    params: {{ port: '{}', max-retry-s: 0.1 }}\n",
            recording.display(),
            tty.display()
        ),
    );
    let launcher = start_launch(&launch);
    std::thread::sleep(std::time::Duration::from_secs(1));
    let sim = Command::new(bin("gait"))
        .args(["sim", "--pty"])
        .arg(&tty)
        .args(["--duration", "98", "--source", "calibration", "--truth"])
        .arg(&truth_path)
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", text(&sim));
    std::thread::sleep(std::time::Duration::from_secs(1));
    stop_launch(launcher);
    let cal = dir.path().join("cal.json");
    let r = gait(&[
        "calibrate",
        &recording.to_string_lossy(),
        "-o",
        &cal.to_string_lossy(),
        "--min-poses",
        "20",
    ]);
    assert!(r.status.success(), "{}", text(&r));
    let cal: serde_json::Value = serde_json::from_slice(&std::fs::read(&cal).unwrap()).unwrap();
    let truth: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&truth_path).unwrap()).unwrap();
    let (mut worst_m, mut worst_acc_b, mut worst_gyr_b) = (0f64, 0f64, 0f64);
    for sensor in ["accelerometer", "gyroscope"] {
        for i in 0..3 {
            for j in 0..3 {
                let d = cal[sensor]["matrix"][i][j].as_f64().unwrap()
                    - truth["source"][sensor]["matrix"][i][j].as_f64().unwrap();
                worst_m = worst_m.max(d.abs());
            }
            let d = (cal[sensor]["bias"][i].as_f64().unwrap()
                - truth["source"][sensor]["bias"][i].as_f64().unwrap())
            .abs();
            if sensor == "accelerometer" {
                worst_acc_b = worst_acc_b.max(d);
            } else {
                worst_gyr_b = worst_gyr_b.max(d);
            }
        }
    }
    eprintln!(
        "through the bridge: matrix error {worst_m:.2e}, accelerometer bias {:.2} mg, gyroscope bias {:.4} °/s",
        worst_acc_b / 9.80665 * 1e3,
        worst_gyr_b.to_degrees()
    );
    assert!(worst_m < 0.0017, "{worst_m}");
    assert!(worst_acc_b < 0.0196, "{worst_acc_b}");
    assert!(worst_gyr_b < 0.05f64.to_radians(), "{worst_gyr_b}");
}

#[test]
fn a_session_without_motion_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("still.imu.csv");
    // One long hold: the unit was never turned.
    write_csv(&csv, &session::generate(&truth(), 1, 60.0, 1.5, 238.0, 4));
    let out = dir.path().join("cal.json");
    assert_clean_failure(
        &gait(&[
            "calibrate",
            &csv.to_string_lossy(),
            "-o",
            &out.to_string_lossy(),
        ]),
        "turning it between holds",
    );
    assert!(!out.exists());
}
