use super::*;
use crate::session::{self, SensorErrors};

fn errors() -> SensorErrors {
    let deg = |d: f64| d.to_radians();
    // Misalignments up to 3°, scale errors up to 5 %, biases up to 0.1 g and 3 °/s.
    let acc = Triad {
        matrix: rows(&acc_matrix(&[
            deg(2.0),
            deg(-1.5),
            deg(3.0),
            1.04,
            0.96,
            1.05,
            0.0,
            0.0,
            0.0,
        ])),
        bias: [0.5, -0.98, 0.3],
    };
    let gyr = Triad {
        matrix: rows(&gyr_matrix(&[
            deg(1.0),
            deg(-2.5),
            deg(3.0),
            deg(0.5),
            deg(-1.0),
            deg(2.0),
            0.95,
            1.03,
            1.05,
        ])),
        bias: [deg(3.0), deg(-2.0), deg(1.0)],
    };
    SensorErrors {
        acc,
        gyr,
        acc_noise_mps2: 0.02,
        gyr_noise_radps: 0.004,
    }
}

fn max_abs_diff(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    (0..3)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .map(|(i, j)| (a[i][j] - b[i][j]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn synthetic_session_errors_are_recovered() {
    let truth = errors();
    let s = session::generate(&truth, 30, 2.0, 1.5, 238.0, 5);
    let poses = poses(&s.acc, &s.gyr, &s.holds);
    let acc = fit_accelerometer(&poses, STANDARD_GRAVITY);
    assert!(acc.converged);
    let gyr = fit_gyroscope(&s.gyr, s.fs, &poses, &acc.triad);
    assert!(gyr.converged);
    let acc_m = max_abs_diff(&acc.triad.matrix, &truth.acc.matrix);
    let acc_b = (0..3)
        .map(|k| (acc.triad.bias[k] - truth.acc.bias[k]).abs())
        .fold(0.0, f64::max);
    let gyr_m = max_abs_diff(&gyr.triad.matrix, &truth.gyr.matrix);
    let gyr_b = (0..3)
        .map(|k| (gyr.triad.bias[k] - truth.gyr.bias[k]).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "acc matrix error {acc_m:.2e} (≈ {:.3} % scale / {:.3}°), bias {:.2} mg; gyr matrix error {gyr_m:.2e} (≈ {:.3} % / {:.3}°), bias {:.4} °/s",
        acc_m * 100.0,
        acc_m.to_degrees(),
        acc_b / STANDARD_GRAVITY * 1e3,
        gyr_m * 100.0,
        gyr_m.to_degrees(),
        gyr_b.to_degrees()
    );
    // 0.2 % scale and 0.1° misalignment: matrix entries within 0.0017; 2 mg; 0.05 °/s.
    assert!(acc_m < 0.0017, "{acc_m}");
    assert!(acc_b < 0.002 * STANDARD_GRAVITY, "{acc_b}");
    assert!(gyr_m < 0.0017, "{gyr_m}");
    assert!(gyr_b < 0.05f64.to_radians(), "{gyr_b}");
}

#[test]
fn poses_in_one_plane_are_poorly_spread() {
    let mut flat = Vec::new();
    for k in 0..12 {
        let a = k as f64 * 0.5;
        flat.push(Pose {
            acc: [a.cos(), a.sin(), 0.0],
            gyr: [0.0; 3],
            start: 0,
            end: 1,
        });
    }
    assert!(pose_spread(&flat) < 1e-9);
    let s = session::generate(&errors(), 30, 2.0, 1.5, 238.0, 5);
    assert!(pose_spread(&poses(&s.acc, &s.gyr, &s.holds)) > 0.1);
}

/// Real data: the imucal example session (raw counts, 204.8 Hz): six faces, and a 360° turn
/// about each axis. The poses are the faces plus short windows along the turns; after the fit
/// every face must read 1 g within 0.5 %.
#[test]
fn real_session_faces_read_one_g_after_calibration() {
    let Some(session) = crate::test_data::imucal_session() else {
        return;
    };
    let (acc, gyr, parts) = (session.acc, session.gyr, session.parts);
    let mut intervals = Vec::new();
    for (name, s, e) in &parts {
        if name.ends_with("_rot") {
            let w = 51; // 0.25 s windows, every 0.5 s along the turn
            intervals.extend((*s..e.saturating_sub(w)).step_by(2 * w).map(|a| (a, a + w)));
        } else {
            intervals.push((*s, *e));
        }
    }
    let all = poses(&acc, &gyr, &intervals);
    assert!(
        all.len() > 30 && pose_spread(&all) > 0.1,
        "{} poses",
        all.len()
    );
    let fit = fit_accelerometer(&all, STANDARD_GRAVITY);
    assert!(fit.converged);
    for (name, s, e) in parts.iter().filter(|p| !p.0.ends_with("_rot")) {
        let face = poses(&acc, &gyr, &[(*s, *e)])[0];
        let g = Vector3::from(fit.triad.apply(face.acc)).norm();
        eprintln!(
            "{name}: |a| = {g:.4} m/s² ({:+.3} %)",
            (g / STANDARD_GRAVITY - 1.0) * 100.0
        );
        assert!((g / STANDARD_GRAVITY - 1.0).abs() < 0.005, "{name}: {g}");
    }
}
