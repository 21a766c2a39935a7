//! `gait noise` end to end: Stable32 reference data through the IMU CSV path.
use gait_e2e::*;

#[test]
fn phase_dat_through_an_imu_csv_matches_stable32() {
    let reference = repo().join("crates/calibration/tests/data/allan-reference");
    let phase: Vec<f64> = std::fs::read_to_string(reference.join("PHASE.DAT"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.trim().parse().unwrap())
        .collect();
    // The default averaging times include every octave, so the octave table is found point for point.
    // PHASE.DAT is phase at τ0 = 1 s: its first difference is the 1 Hz rate a gyroscope gives.
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("phase.imu.csv");
    let mut rows_text =
        String::from("t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n");
    for (i, w) in phase.windows(2).enumerate() {
        rows_text.push_str(&format!("{i},0,0,9.81,{:?},0,0\n", w[1] - w[0]));
    }
    std::fs::write(&csv, rows_text).unwrap();
    let json = dir.path().join("noise.json");
    let svg = dir.path().join("noise.svg");
    let model = dir.path().join("model.json");
    let out = gait(&[
        "noise",
        &csv.to_string_lossy(),
        "--json",
        &json.to_string_lossy(),
        "--plot",
        &svg.to_string_lossy(),
        "--model",
        &model.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(report["sampling_rate_hz"], 1.0);
    let axis = &report["axes"]["gyr_x_rads"];
    let table = std::fs::read_to_string(reference.join("phase_dat_oadev_octave.txt")).unwrap();
    let rows: Vec<(f64, f64)> = table
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            (f[1], f[5])
        })
        .collect();
    for (tau, sigma) in rows {
        let i = axis["tau_s"]
            .as_array()
            .unwrap()
            .iter()
            .position(|t| t.as_f64() == Some(tau))
            .unwrap();
        let ours = axis["oadev"][i].as_f64().unwrap();
        assert!(
            ((ours - sigma) / sigma).abs() < 1e-4,
            "tau {tau}: {ours} vs {sigma}"
        );
    }
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    let model: serde_json::Value = serde_json::from_slice(&std::fs::read(&model).unwrap()).unwrap();
    assert_eq!(model["format"], "gait-noise-model/1");
}

#[test]
fn noise_refuses_records_it_cannot_characterise() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("short.imu.csv");
    std::fs::write(
        &csv,
        "t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n0,0,0,9.8,0,0,0\n",
    )
    .unwrap();
    let json = dir.path().join("n.json");
    assert_clean_failure(
        &gait(&[
            "noise",
            &csv.to_string_lossy(),
            "--json",
            &json.to_string_lossy(),
        ]),
        "fewer than 3 samples",
    );
    assert!(!json.exists());
}

/// A row with a NaN (skipped by the CSV reader) or a gap in the time stamps would shift every
/// later sample of the Allan series: refused, with what and where.
#[test]
fn noise_refuses_a_record_with_a_hole() {
    let dir = tempfile::tempdir().unwrap();
    let head = "t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n";
    let rows = |skip: usize, nan: usize| {
        let mut text = head.to_owned();
        for i in (0..2000).filter(|i| *i != skip) {
            let acc_z = if i == nan {
                "NaN".to_owned()
            } else {
                format!("{}", 9.81 + 0.01 * ((i * 7919) % 13) as f64)
            };
            text += &format!("{},0,0,{acc_z},0.001,0,0\n", i as f64 * 0.01);
        }
        text
    };
    let json = dir.path().join("n.json");
    let run = |name: &str, text: String| {
        let csv = dir.path().join(name);
        std::fs::write(&csv, text).unwrap();
        gait(&[
            "noise",
            &csv.to_string_lossy(),
            "--json",
            &json.to_string_lossy(),
        ])
    };
    assert_clean_failure(
        &run("nan.imu.csv", rows(usize::MAX, 500)),
        "1 row(s) with NaN",
    );
    assert!(!json.exists());
    assert_clean_failure(
        &run("gap.imu.csv", rows(500, usize::MAX)),
        "s without samples at t = 4.990 s",
    );
    assert!(!json.exists());
    let whole = run("whole.imu.csv", rows(usize::MAX, usize::MAX));
    assert!(whole.status.success(), "{}", text(&whole));
}
