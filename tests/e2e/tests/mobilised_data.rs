//! Recordings in the Mobilise-D Matlab format (`tests/e2e/mobilised_to_lab.py`): mobgap's
//! example data (`data.mat` + `infoForAlgo.mat`, from the mobgap sdist on PyPI; CI sets
//! `GAIT_E2E_MOBILISED_DATA` to it) converted gives `../shared/data/mobgap-lab` — the same
//! trials, samples and references, the references' times one sample earlier (the Matlab
//! references count a time as a 1-based sample) — and `gait analyze-eval` scores the converted
//! folder.
use std::path::{Path, PathBuf};
use std::process::Command;

use gait_e2e::*;
use serde_json::Value;

const TIME_KEYS: [&str; 3] = ["t_s", "start_s", "end_s"];

/// Every difference between a converted reference (`ours`) and the project's (`shared`): numbers
/// equal (times `shift` earlier), missing values (`NaN` or `null` there) `null` here.
fn differences(
    ours: &Value,
    shared: &Value,
    path: &str,
    key: &str,
    shift: f64,
    out: &mut Vec<String>,
) {
    match (ours, shared) {
        (Value::Object(a), Value::Object(b)) => {
            // The project's step durations are a subset of the bout's; the evaluation reads none.
            let keys = |o: &serde_json::Map<String, Value>| {
                let mut k: Vec<String> = o
                    .keys()
                    .filter(|k| *k != "step_durations_s")
                    .cloned()
                    .collect();
                k.sort();
                k
            };
            if keys(a) != keys(b) {
                out.push(format!("{path}: keys {:?} vs {:?}", keys(a), keys(b)));
                return;
            }
            for k in keys(b) {
                differences(&a[&k], &b[&k], &format!("{path}.{k}"), &k, shift, out);
            }
        }
        (Value::Array(a), Value::Array(b)) => {
            if a.len() != b.len() {
                out.push(format!("{path}: {} items vs {}", a.len(), b.len()));
                return;
            }
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                differences(x, y, &format!("{path}[{i}]"), key, shift, out);
            }
        }
        (Value::Null, Value::Null) => {}
        (a, Value::Number(b)) => {
            let b = b.as_f64().unwrap_or(f64::NAN);
            let in_reference = path.contains(".systems.");
            let expected = if in_reference && TIME_KEYS.contains(&key) {
                b - shift
            } else {
                b
            };
            match a.as_f64() {
                Some(a) if (a - expected).abs() <= 1e-9 * expected.abs().max(1.0) => {}
                _ => out.push(format!("{path}: {a} vs {expected}")),
            }
        }
        (a, b) if a == b => {}
        (a, b) => out.push(format!("{path}: {a} vs {b}")),
    }
}

/// An IMU CSV's rows, after checking its header.
fn read_csv(path: &Path) -> Vec<Vec<f64>> {
    let (header, rows) = csv_rows(path);
    assert_eq!(
        header,
        "t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads",
        "{}",
        path.display()
    );
    rows
}

fn pooled_ic_f1(eval: &Value, system: &str) -> f64 {
    let (mut tp, mut fp, mut fn_) = (0.0, 0.0, 0.0);
    for row in eval
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["system"] == system)
    {
        let ic = &row["score"]["initial_contacts"];
        tp += ic["tp"].as_f64().unwrap();
        fp += ic["fp"].as_f64().unwrap();
        fn_ += ic["fn_"].as_f64().unwrap();
    }
    2.0 * tp / (2.0 * tp + fp + fn_)
}

#[test]
fn mobilised_matlab_data_converts_to_the_evaluation_format() {
    let Some(python) = python_with("numpy, scipy") else {
        skipped("set GAIT_E2E_PYTHON to a Python with numpy and scipy (CI does)");
        return;
    };
    let Some(source) = std::env::var_os("GAIT_E2E_MOBILISED_DATA").map(PathBuf::from) else {
        skipped(
            "set GAIT_E2E_MOBILISED_DATA to mobgap's example_data/data (mobgap 1.2.0 sdist; CI does)",
        );
        return;
    };
    let Some(shared) = shared_data("mobgap-lab") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let converted = dir.path().join("converted");
    let out = Command::new(&python)
        .arg(repo().join("tests/e2e/mobilised_to_lab.py"))
        .arg(&source)
        .arg(&converted)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));

    let mut trials = 0;
    for entry in std::fs::read_dir(&shared).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let Some(trial) = name.strip_suffix(".reference.json") else {
            continue;
        };
        trials += 1;
        let ours = reference_json(&converted.join(&name));
        let theirs = reference_json(&path);
        let fs = theirs["sampling_rate_hz"].as_f64().unwrap();
        let mut found = Vec::new();
        differences(&ours, &theirs, trial, "", 1.0 / fs, &mut found);
        assert!(
            found.is_empty(),
            "{} differences, first: {:#?}",
            found.len(),
            &found[..found.len().min(5)]
        );

        let csv = format!("{trial}.imu.csv");
        let (a, b) = (
            read_csv(&converted.join(&csv)),
            read_csv(&shared.join(&csv)),
        );
        assert_eq!(a.len(), b.len(), "{csv}: rows");
        for (x, y) in a.iter().zip(&b) {
            assert!(
                (x[0] - y[0]).abs() < 1e-9,
                "{csv}: time {} vs {}",
                x[0],
                y[0]
            );
            for c in 1..4 {
                // The project's CSVs come from mobgap's data_csv, whose g-to-m/s² round trip scales
                // the accelerometer by 9.80665 / 9.8033 (+0.034 %).
                let tolerance = 5e-4 * y[c].abs() + 1e-5;
                assert!(
                    (x[c] - y[c]).abs() <= tolerance,
                    "{csv}: acc {} vs {}",
                    x[c],
                    y[c]
                );
            }
            for c in 4..7 {
                assert!(
                    (x[c] - y[c]).abs() < 1e-6,
                    "{csv}: gyr {} vs {}",
                    x[c],
                    y[c]
                );
            }
        }
    }
    assert_eq!(trials, 9);

    let on_converted = evaluation_json_of("analyze-eval", &converted);
    let on_shared = evaluation_json_of("analyze-eval", &shared);
    for system in ["INDIP", "Stereophoto"] {
        let (a, b) = (
            pooled_ic_f1(&on_converted, system),
            pooled_ic_f1(&on_shared, system),
        );
        eprintln!("{system}: pooled IC F1 {a:.3} converted, {b:.3} as the project has them");
        assert!((a - b).abs() < 0.02, "{system}: {a} vs {b}");
    }
}
