//! `gait calibrate`: the in-field calibration from a move-and-hold session — static poses
//! found by the detector, the accelerometer and gyroscope fits, a verdict, and the calibration
//! file (`gait-calibration/1`, JSON) the calibrator node loads.
use std::path::PathBuf;

use anyhow::bail;
use nalgebra::Vector3;

use gait_calibration::fong::{self, Pose, STANDARD_GRAVITY, Triad};
use gait_calibration::static_detect::{self, StaticParams};
use gait_model::formats::calibration::{CalibrationFile, TriadCalibration};

#[derive(clap::Args, Debug, Clone)]
pub struct CalibrateArgs {
    /// The session: a recording (.mcap) or an IMU CSV (SI units)
    pub input: PathBuf,
    /// Calibration file to write (JSON); written only when the verdict is ok
    #[arg(short, long)]
    pub output: PathBuf,
    /// Sampling rate in Hz (default: from the time stamps)
    #[arg(long)]
    pub fs: Option<f64>,
    /// Local gravity, m/s²
    #[arg(long, default_value_t = STANDARD_GRAVITY)]
    pub gravity: f64,
    /// Fewest static poses accepted (the fit has 9 unknowns per sensor; 12+ recommended)
    #[arg(long, default_value_t = 12)]
    pub min_poses: usize,
    /// Shortest hold counted as a pose, seconds
    #[arg(long, default_value_t = 1.0)]
    pub min_hold_s: f64,
}

fn report(t: &Triad, residual_rms: f64, converged: bool) -> TriadCalibration {
    TriadCalibration {
        matrix: t.matrix,
        bias: t.bias,
        residual_rms,
        converged,
    }
}

/// Largest misalignment angle (degrees) and largest scale error (fraction) of a matrix.
fn deviations(m: &[[f64; 3]; 3]) -> (f64, f64) {
    let mut misalignment = 0f64;
    let mut scale = 0f64;
    for i in 0..3 {
        let norm = (m[i][0].powi(2) + m[i][1].powi(2) + m[i][2].powi(2)).sqrt();
        scale = scale.max((norm - 1.0).abs());
        misalignment = misalignment.max((m[i][i] / norm).clamp(-1.0, 1.0).acos().to_degrees());
    }
    (misalignment, scale)
}

/// Runs the calibration; fails with what to do when the session cannot give a sound one.
pub fn run(args: &CalibrateArgs) -> anyhow::Result<CalibrationFile> {
    gait_io::files::refuse_overwriting_inputs(&args.output, &[&args.input])?;
    let (series, t) = crate::noise::read_series(&args.input)?;
    let fs = match args.fs {
        Some(fs) if fs.is_finite() && fs > 0.0 => fs,
        Some(fs) => bail!("--fs must be positive, got {fs}"),
        None => {
            anyhow::ensure!(
                t.len() > 2 && t[t.len() - 1] > t[0],
                "the session has no usable time stamps"
            );
            (t.len() - 1) as f64 / (t[t.len() - 1] - t[0])
        }
    };
    let column = |k: usize| &series[k].values;
    let acc: Vec<[f64; 3]> = (0..t.len())
        .map(|i| [column(0)[i], column(1)[i], column(2)[i]])
        .collect();
    let gyr: Vec<[f64; 3]> = (0..t.len())
        .map(|i| [column(3)[i], column(4)[i], column(5)[i]])
        .collect();
    anyhow::ensure!(
        acc.iter()
            .chain(&gyr)
            .all(|v| v.iter().all(|x| x.is_finite())),
        "the session has NaN or infinite values"
    );
    let rest = quiet_variance(&acc, &gyr, fs);
    let params = StaticParams {
        min_duration_s: args.min_hold_s,
        ..Default::default()
    };
    let holds = static_detect::static_intervals(&acc, &gyr, fs, rest, params);
    let poses = fong::poses(&acc, &gyr, &holds);
    if poses.len() < args.min_poses.max(9) {
        bail!(
            "only {} static poses found (need at least {}): hold the unit still for {} s or more in each of many different orientations, turning it between holds",
            poses.len(),
            args.min_poses.max(9),
            args.min_hold_s
        );
    }
    let spread = fong::pose_spread(&poses);
    if spread < 0.05 {
        bail!(
            "the poses do not point gravity in enough directions (spread {spread:.3} < 0.05): they lie nearly in a plane; also lay the unit on its other faces"
        );
    }
    let moves = moves_with_rotation(&gyr, &poses);
    if moves * 2 < poses.len() - 1 {
        bail!(
            "only {moves} of the {} moves between holds contain a rotation: the gyroscope cannot be calibrated; turn the unit between holds",
            poses.len() - 1
        );
    }
    let acc_fit = fong::fit_accelerometer(&poses, args.gravity);
    let gyr_fit = fong::fit_gyroscope(&gyr, fs, &poses, &acc_fit.triad);
    let mut problems = Vec::new();
    let mut warnings = Vec::new();
    if !acc_fit.converged || !gyr_fit.converged {
        problems.push("the fit did not converge".to_owned());
    }
    for (name, triad, bias_limit, unit) in [
        ("accelerometer", &acc_fit.triad, 0.5 * args.gravity, "m/s²"),
        ("gyroscope", &gyr_fit.triad, 10f64.to_radians(), "rad/s"),
    ] {
        let (mis, scale) = deviations(&triad.matrix);
        if mis > 10.0 || scale > 0.2 {
            problems.push(format!(
                "{name}: implausible misalignment {mis:.1}° / scale error {:.1} %",
                scale * 100.0
            ));
        } else if mis > 5.0 || scale > 0.1 {
            warnings.push(format!(
                "{name}: large misalignment {mis:.1}° / scale error {:.1} %",
                scale * 100.0
            ));
        }
        let b = Vector3::from(triad.bias).norm();
        if b > bias_limit {
            problems.push(format!("{name}: implausible bias {b:.3} {unit}"));
        }
    }
    if acc_fit.residual_rms > 0.05 {
        warnings.push(format!(
            "accelerometer residual {:.3} m/s² is high: some holds may not have been still",
            acc_fit.residual_rms
        ));
    }
    let verdict = if problems.is_empty() {
        "ok".to_owned()
    } else {
        problems.join("; ")
    };
    let file = CalibrationFile {
        format: Default::default(),
        method: "Fong, Ong & Nee 2008 / Tedaldi et al. 2014, Levenberg-Marquardt".into(),
        model: "calibrated = matrix * (raw - bias); accelerometer matrix = T K (T upper unitriangular), gyroscope matrix = T_g K_g".into(),
        gravity_mps2: args.gravity,
        sampling_rate_hz: fs,
        poses: poses.len(),
        pose_spread: spread,
        accelerometer: report(&acc_fit.triad, acc_fit.residual_rms, acc_fit.converged),
        gyroscope: report(&gyr_fit.triad, gyr_fit.residual_rms, gyr_fit.converged),
        verdict,
        warnings,
    };
    if file.verdict != "ok" {
        bail!("calibration rejected: {}", file.verdict);
    }
    gait_io::files::write_atomically(&args.output, &serde_json::to_vec_pretty(&file)?)?;
    Ok(file)
}

/// Per-axis variance of the quietest stretches (10th percentile of 0.5 s windows): the rest
/// noise the static detector compares against, without needing a separate rest recording.
fn quiet_variance(acc: &[[f64; 3]], gyr: &[[f64; 3]], fs: f64) -> static_detect::RestVariance {
    let w = ((0.5 * fs) as usize).max(4);
    let mut per_axis: [Vec<f64>; 6] = Default::default();
    for start in (0..acc.len().saturating_sub(w)).step_by(w) {
        let v = static_detect::rest_variance(&acc[start..start + w], &gyr[start..start + w]);
        for k in 0..6 {
            per_axis[k].push(v[k]);
        }
    }
    std::array::from_fn(|k| {
        let v = &mut per_axis[k];
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 10).copied().unwrap_or(1e-6)
    })
}

/// Moves (between consecutive poses) during which the unit turned noticeably.
fn moves_with_rotation(gyr: &[[f64; 3]], poses: &[Pose]) -> usize {
    poses
        .windows(2)
        .filter(|p| {
            let bias = Vector3::from(p[0].gyr);
            gyr[p[0].end..p[1].start]
                .iter()
                .any(|w| (Vector3::from(*w) - bias).norm() > 0.2)
        })
        .count()
}
