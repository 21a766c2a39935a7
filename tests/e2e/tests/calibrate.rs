//! `gait calibrate` end to end on synthetic move-and-hold sessions with known sensor errors.
use gait_calibrator::fong::Triad;
use gait_calibrator::session::{self, SensorErrors};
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
