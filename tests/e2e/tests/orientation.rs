//! The orientation filter end to end: the node on the bus gives the same estimates as
//! `gait orientation` on the same recording; `gait orientation --published` agrees with the
//! independent Python implementations run now (ahrs, vqf); the BROAD evaluation meets its targets.
use std::path::Path;
use std::process::Command;

use gait_e2e::*;
use gait_schemas::foxglove::FrameTransform;
use gait_schemas::v1::Orientation;
use prost::Message;

const WALK: &str = "recordings/lab-walk.mcap";

fn read_quaternions(path: &Path) -> Vec<[f64; 5]> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t_s,q_w,q_x,q_y,q_z"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3], v[4]]
        })
        .collect()
}

#[test]
fn the_node_gives_the_offline_estimates_and_a_pelvis_frame() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let walk = repo().join(WALK);
    let launch = write_launch(
        dir.path(),
        free_port(),
        &format!(
            "  - id: recorder\n    bin: gait-recorder\n    params: {{ output: '{}' }}\n  - id: orientation\n    bin: gait-orientation-filter\n  - id: replay\n    bin: gait-replay\n    args: ['{}']\n    params: {{ rate: 0 }}\n    on_exit: shutdown\n",
            out.display(),
            walk.display()
        ),
    );
    let output = gait(&["launch", &launch.to_string_lossy()]);
    assert!(output.status.success(), "{}", text(&output));
    let recording = only_recording(&out);
    let messages = read_independently(&recording);
    let live: Vec<Orientation> = on_topic(&messages, "gait/lb01/orientation")
        .iter()
        .map(|m| Orientation::decode(m.data.as_slice()).unwrap())
        .collect();
    let tf = on_topic(&messages, "gait/lb01/tf");
    assert_eq!(live.len(), 1246, "one estimate per sample of the walk");
    assert_eq!(tf.len(), live.len());
    assert_eq!(tf[0].schema, "foxglove.FrameTransform");
    let t = FrameTransform::decode(tf[0].data.as_slice()).unwrap();
    assert_eq!(
        (t.parent_frame_id.as_str(), t.child_frame_id.as_str()),
        ("world", "pelvis")
    );

    let csv = dir.path().join("walk.csv");
    let offline = gait(&[
        "orientation",
        &walk.to_string_lossy(),
        "--csv",
        &csv.to_string_lossy(),
    ]);
    assert!(offline.status.success(), "{}", text(&offline));
    let offline = read_quaternions(&csv);
    assert_eq!(offline.len(), live.len());
    for (i, (o, l)) in offline.iter().zip(&live).enumerate() {
        let q = l.orientation.unwrap();
        assert_eq!(
            [o[1], o[2], o[3], o[4]],
            [q.w, q.x, q.y, q.z],
            "sample {i}: live != offline"
        );
        assert_eq!(l.source_seq, i as u64);
    }
    // Standing upright at the start: pelvis tilt and obliquity within a few degrees.
    let first = &live[50];
    assert!(
        first.obliquity_deg.abs() < 10.0 && first.tilt_deg.abs() < 15.0,
        "{first:?}"
    );
    // Earth-frame acceleration without gravity: zero mean over the walk (within 0.3 m/s²).
    let mean_z: f64 = live
        .iter()
        .map(|o| o.earth_acc_mps2.unwrap().z)
        .sum::<f64>()
        / live.len() as f64;
    assert!(mean_z.abs() < 0.3, "mean vertical acceleration {mean_z}");
    if let Some(counts) = python_counts(&recording) {
        assert_eq!(counts["gait/lb01/tf"], 1246);
        assert_eq!(counts["gait/lb01/orientation"], 1246);
    }
}

#[test]
fn published_filters_agree_with_ahrs_and_vqf_run_now() {
    let Some(python) = python_with("ahrs, vqf") else {
        skipped("set GAIT_E2E_PYTHON to a Python with ahrs and vqf (CI does)");
        return;
    };
    let script = repo().join("tests/e2e/orientation_reference.py");
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("input.imu.csv");
    let py = |args: &[&str]| {
        let out = Command::new(&python)
            .arg(&script)
            .args(args)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
    };
    py(&["input", &input.to_string_lossy()]);
    let cases: [(&str, &[&str], &[&str]); 6] = [
        ("madgwick-imu", &["--algorithm", "madgwick"], &[]),
        ("madgwick-marg", &["--algorithm", "madgwick", "--mag"], &[]),
        (
            "mahony-imu",
            &["--algorithm", "mahony", "--kp", "1", "--ki", "0.3"],
            &["--kp", "1", "--ki", "0.3"],
        ),
        (
            "mahony-marg",
            &["--algorithm", "mahony", "--mag", "--kp", "1", "--ki", "0.3"],
            &["--kp", "1", "--ki", "0.3"],
        ),
        ("basic-vqf-6d", &["--algorithm", "basic-vqf"], &[]),
        ("basic-vqf-9d", &["--algorithm", "basic-vqf", "--mag"], &[]),
    ];
    for (name, ours, theirs) in cases {
        let reference = dir.path().join(format!("{name}.ref.csv"));
        let mut args = vec![
            "run",
            name,
            input.to_str().unwrap(),
            reference.to_str().unwrap(),
        ];
        args.extend_from_slice(theirs);
        py(&args);
        let csv = dir.path().join(format!("{name}.csv"));
        let mut args = vec![
            "orientation",
            input.to_str().unwrap(),
            "--published",
            "--fs",
            "100",
            "--csv",
            csv.to_str().unwrap(),
        ];
        args.extend_from_slice(ours);
        let out = gait(&args);
        assert!(out.status.success(), "{}", text(&out));
        let (a, b) = (read_quaternions(&csv), read_quaternions(&reference));
        assert_eq!(a.len(), b.len());
        let mut worst: f64 = 0.0;
        for (x, y) in a.iter().zip(&b) {
            let mut r = [y[1], y[2], y[3], y[4]];
            if name == "madgwick-marg" {
                // Madgwick's MARG frame has north on x; `gait orientation` publishes ENU: R_z(90°) ⊗ q.
                let (c, s) = (
                    std::f64::consts::FRAC_PI_4.cos(),
                    std::f64::consts::FRAC_PI_4.sin(),
                );
                r = [
                    c * r[0] - s * r[3],
                    c * r[1] - s * r[2],
                    c * r[2] + s * r[1],
                    c * r[3] + s * r[0],
                ];
            }
            let d1 = (0..4).map(|k| (x[k + 1] - r[k]).abs()).fold(0.0, f64::max);
            let d2 = (0..4).map(|k| (x[k + 1] + r[k]).abs()).fold(0.0, f64::max);
            worst = worst.max(d1.min(d2));
        }
        eprintln!("{name}: max component difference {worst:.2e}");
        assert!(worst < 1e-6, "{name}: {worst:e}");
    }
}

#[test]
fn broad_evaluation_meets_the_targets() {
    let Some(results) = evaluation_json("orientation-eval", "broad-subset") else {
        return;
    };
    let ours: Vec<&serde_json::Value> = results
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["algorithm"] == "basic-vqf" && r["variant"] == "improved")
        .collect();
    assert_eq!(ours.len(), 8, "8 BROAD trials");
    let mean = |f: &dyn Fn(&serde_json::Value) -> f64| {
        ours.iter().map(|r| f(r)).sum::<f64>() / ours.len() as f64
    };
    let incl_6d = mean(&|r| r["errors_6d"]["inclination_rmse_deg"].as_f64().unwrap());
    let di_6d = mean(&|r| r["errors_6d"]["di_mean_rad"].as_f64().unwrap());
    let di_9d = mean(&|r| r["errors_9d"]["di_mean_rad"].as_f64().unwrap());
    // Published tuned 9D Madgwick on all of BROAD: 2.71° inclination; the thesis's DI: 0.0667 rad.
    assert!(incl_6d < 2.71, "mean 6D inclination RMSE {incl_6d}°");
    assert!(
        di_6d < 0.0667 && di_9d < 0.0667,
        "DI 6D {di_6d}, 9D {di_9d}"
    );
}

#[test]
fn bad_orientation_inputs_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("o.csv");
    let c = csv.to_string_lossy();
    let walk = repo().join(WALK);
    let w = walk.to_string_lossy();
    assert_clean_failure(
        &gait(&["orientation", "missing.imu.csv", "--csv", &c]),
        "cannot open",
    );
    assert_clean_failure(
        &gait(&["orientation", &w, "--mag", "--csv", &c]),
        "no magnetometer",
    );
    assert_clean_failure(
        &gait(&["orientation", &w, "--beta=-1", "--csv", &c]),
        "--beta",
    );
    assert_clean_failure(
        &gait(&["orientation", &w, "--fs", "0", "--csv", &c]),
        "--fs",
    );
    let model = dir.path().join("model.json");
    std::fs::write(&model, "{\"format\": \"something-else\"}").unwrap();
    assert_clean_failure(
        &gait(&[
            "orientation",
            &w,
            "--noise-model",
            &model.to_string_lossy(),
            "--csv",
            &c,
        ]),
        "gait-noise-model/1",
    );
    assert!(!csv.exists(), "no output left behind");
}
