//! `gait orientation` (per-sample quaternions of a recording or CSV) and `gait orientation-eval`
//! (errors against an optical reference, BROAD's metrics). Both run the node's core in process.
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use gait_model::AxisMap;

pub use gait_io::files::{refuse_overwriting_inputs, write_atomically, write_atomically_with};
use gait_io::{Input, ReadOptions, read_input};
use gait_model::quat::{self, Quat};
use gait_orientation::estimator::{
    AccRejection, Algorithm, Estimate, EstimatorConfig, ImuSample, OrientationEstimator,
};

/// Runs the core over the samples; one estimate per sample (in order).
pub fn estimate(config: &EstimatorConfig, samples: &[ImuSample]) -> Vec<Estimate> {
    let mut core = OrientationEstimator::new(config.clone());
    let mut out = Vec::with_capacity(samples.len());
    for s in samples {
        out.extend(core.push(*s));
    }
    out.extend(core.finish());
    out
}

/// Filter settings shared by `gait orientation`, the node and the evaluation.
#[derive(clap::Args, Debug, Clone)]
pub struct FilterArgs {
    /// Orientation filter
    #[arg(long, default_value = "basic-vqf", value_parser = crate::options::one_of::<Algorithm>(&Algorithm::NAMES))]
    pub algorithm: Algorithm,
    /// Use the magnetometer (9D: heading from magnetic north, ENU)
    #[arg(long)]
    pub mag: bool,
    /// The filter exactly as published: identity start, no rest-bias estimation, no acceleration rejection
    #[arg(long)]
    pub published: bool,
    /// Ignore accelerometer samples whose norm is more than 0.2 g from gravity (off by default: it made every filter worse on BROAD)
    #[arg(long, conflicts_with = "published")]
    pub reject_acc: bool,
    /// Madgwick gain β [default: from --noise-model, else 0.1]
    #[arg(long)]
    pub beta: Option<f64>,
    /// Noise model of the unit (`gait noise --model`): β = √(3/4)·gyroscope white noise
    #[arg(long)]
    pub noise_model: Option<PathBuf>,
    /// Mahony proportional gain (on the full cross product; Mahony's reference code: 0.5)
    #[arg(long, default_value_t = 0.5)]
    pub kp: f64,
    /// Mahony integral gain (bias); Mahony's reference code: 0
    #[arg(long, default_value_t = 0.0)]
    pub ki: f64,
    /// BasicVQF accelerometer time constant, s
    #[arg(long, default_value_t = 3.0)]
    pub tau_acc: f64,
    /// BasicVQF magnetometer time constant, s
    #[arg(long, default_value_t = 9.0)]
    pub tau_mag: f64,
    /// Sampling rate, Hz: the samples are taken as evenly spaced at this rate (offline: the input's time stamps are ignored, row n of a CSV is at n / HZ and it needs no t_s column; the node: the nominal rate) [default: from the time stamps]
    #[arg(long)]
    pub fs: Option<f64>,
}

impl FilterArgs {
    /// The files a command reads: its input and the noise model, if any.
    pub fn inputs<'a>(&'a self, input: &'a Path) -> Vec<&'a Path> {
        std::iter::once(input)
            .chain(self.noise_model.as_deref())
            .collect()
    }

    pub fn config(&self) -> anyhow::Result<EstimatorConfig> {
        let mut c = if self.published {
            EstimatorConfig::published(self.algorithm)
        } else {
            EstimatorConfig::improved(self.algorithm)
        };
        c.use_mag = self.mag;
        if self.reject_acc {
            c.acc_rejection = Some(AccRejection::default());
        }
        c.k_p = self.kp;
        c.k_i = self.ki;
        c.tau_acc_s = self.tau_acc;
        c.tau_mag_s = self.tau_mag;
        if let Some(fs) = self.fs {
            if !(fs.is_finite() && fs > 0.0) {
                bail!("--fs {fs}: the sampling rate must be a positive number of Hz");
            }
            c.rate_hz = Some(fs);
        }
        if let Some(path) = &self.noise_model {
            c.beta = beta_from_model(path)?;
        }
        if let Some(beta) = self.beta {
            if !(beta.is_finite() && beta >= 0.0) {
                bail!("--beta {beta}: the gain must be a non-negative number");
            }
            c.beta = beta;
        }
        Ok(c)
    }
}

/// β of a `gait-noise-model/1` file (written by `gait noise --model`).
fn beta_from_model(path: &Path) -> anyhow::Result<f64> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let model = gait_model::formats::NoiseModel::from_slice(&bytes).with_context(|| {
        format!(
            "{} is not a gait-noise-model/1 file (write one with `gait noise --model`)",
            path.display()
        )
    })?;
    model
        .madgwick_beta
        .filter(|b| b.is_finite() && *b >= 0.0)
        .with_context(|| format!("{}: no usable madgwick_beta", path.display()))
}

#[derive(clap::Args, Debug, Clone)]
pub struct OrientationArgs {
    /// Recording (.mcap with gait.v1.ImuCalibrated) or IMU CSV (t_s, acc_*_mps2, gyr_*_rads[, mag_*_ut])
    pub input: PathBuf,
    /// Where each sensor axis points in the body (x forward, y left, z up); without it the output is sensor -> earth
    #[arg(long)]
    pub axes: Option<AxisMap>,
    /// A recording of several units: this unit's stream (its id in gait/ID/…)
    #[arg(long, value_name = "ID")]
    pub device: Option<String>,
    #[command(flatten)]
    pub filter: FilterArgs,
    /// Output CSV: t_s,q_w,q_x,q_y,q_z (sensor -> earth, earth z up)
    #[arg(long)]
    pub csv: PathBuf,
}

pub fn run(args: &OrientationArgs) -> anyhow::Result<String> {
    refuse_overwriting_inputs(&args.csv, &args.filter.inputs(&args.input))?;
    let config = args.filter.config()?;
    let read = ReadOptions {
        axes: args.axes,
        fs: args.filter.fs,
        device: args.device.clone(),
    };
    let input = read_input(&args.input, &read)?;
    if args.filter.mag && !input.has_mag {
        bail!(
            "{}: --mag given but the input has no magnetometer",
            args.input.display()
        );
    }
    let estimates = estimate(&config, &input.samples);
    let mut text = String::with_capacity(estimates.len() * 64);
    text.push_str("t_s,q_w,q_x,q_y,q_z\n");
    for e in &estimates {
        use std::fmt::Write as _;
        let _ = writeln!(text, "{},{},{},{},{}", e.t_s, e.q.w, e.q.i, e.q.j, e.q.k);
    }
    gait_io::write_output(&args.csv, |w| Ok(w.write_all(text.as_bytes())?))?;
    Ok(format!(
        "{} samples -> {} ({}{}{}; {} non-finite rows skipped, {} beyond any sensor's range)",
        estimates.len(),
        args.csv.display(),
        config.algorithm.name(),
        if config.use_mag { " 9D" } else { " 6D" },
        if args.filter.published {
            ", as published"
        } else {
            ""
        },
        input.skipped_non_finite,
        input.skipped_out_of_range
    ))
}

/// Errors of one run against the reference, BROAD's definitions, over the `movement` samples.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Errors {
    pub inclination_rmse_deg: f64,
    pub heading_rmse_deg: f64,
    pub total_rmse_deg: f64,
    /// The thesis's deviation index, mean of 2·acos(|⟨q̂, q⟩|), rad.
    pub di_mean_rad: f64,
    /// The one heading alignment applied to the whole trial, degrees.
    pub heading_alignment_deg: f64,
    pub samples: usize,
}

/// Compares estimates with the reference: one fixed heading alignment for the whole trial (the
/// circular mean of the heading offsets over the counted samples), never per sample.
pub fn compare(estimates: &[Estimate], input: &Input) -> Option<Errors> {
    let by_t: Vec<(Quat, Quat)> = estimates
        .iter()
        .zip(
            input
                .samples
                .iter()
                .zip(&input.reference)
                .zip(&input.movement),
        )
        .filter_map(|(e, ((s, r), m))| {
            debug_assert_eq!(e.t_s, s.t_s);
            r.filter(|_| *m).map(|r| (e.q, r))
        })
        .collect();
    if by_t.is_empty() {
        return None;
    }
    let (mut s, mut c) = (0.0, 0.0);
    for (q, r) in &by_t {
        let h = quat::heading_offset(q, r);
        s += h.sin();
        c += h.cos();
    }
    let alignment = s.atan2(c);
    let (mut incl, mut head, mut total, mut di) = (0.0, 0.0, 0.0, 0.0);
    for (q, r) in &by_t {
        let aligned = quat::about_vertical(-alignment, q);
        let (t, h, i) = quat::errors(&aligned, r);
        incl += i * i;
        head += h * h;
        total += t * t;
        di += t;
    }
    let n = by_t.len() as f64;
    Some(Errors {
        inclination_rmse_deg: (incl / n).sqrt().to_degrees(),
        heading_rmse_deg: (head / n).sqrt().to_degrees(),
        total_rmse_deg: (total / n).sqrt().to_degrees(),
        di_mean_rad: di / n,
        heading_alignment_deg: alignment.to_degrees(),
        samples: by_t.len(),
    })
}

/// `f` over every file, one thread per file (evaluation trials are independent); the first error wins.
pub fn per_file_in_parallel<R: Send>(
    files: &[PathBuf],
    f: impl Fn(&Path) -> anyhow::Result<R> + Sync,
) -> anyhow::Result<Vec<R>> {
    std::thread::scope(|scope| {
        let handles: Vec<_> = files.iter().map(|file| scope.spawn(|| f(file))).collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| bail!("evaluation thread failed"))
            })
            .collect()
    })
}

#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Folder of IMU CSVs with ref_q_* and movement columns (e.g. ../shared/data/broad-subset)
    #[arg(default_value = "../shared/data/broad-subset")]
    pub dir: PathBuf,
    /// Algorithms to evaluate [default: all]
    #[arg(long, value_delimiter = ',', value_parser = crate::options::one_of::<Algorithm>(&Algorithm::NAMES))]
    pub algorithm: Vec<Algorithm>,
    /// Write every figure as JSON
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct TrialResult {
    pub trial: String,
    pub algorithm: &'static str,
    pub variant: &'static str,
    /// 6D inclination (no magnetometer).
    pub errors_6d: Errors,
    /// 9D (magnetometer), when the trial has one.
    pub errors_9d: Option<Errors>,
}

pub fn evaluate(args: &EvalArgs) -> anyhow::Result<Vec<TrialResult>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(&args.dir)
        .with_context(|| format!("cannot read {}", args.dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".imu.csv"))
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("{}: no *.imu.csv files", args.dir.display());
    }
    let algorithms = if args.algorithm.is_empty() {
        vec![Algorithm::Madgwick, Algorithm::Mahony, Algorithm::BasicVqf]
    } else {
        args.algorithm.clone()
    };
    let results = per_file_in_parallel(&files, |file| evaluate_trial(file, &algorithms))?;
    let results: Vec<TrialResult> = results.into_iter().flatten().collect();
    if let Some(path) = &args.json {
        write_atomically(path, &serde_json::to_vec_pretty(&results)?)?;
    }
    Ok(results)
}

fn evaluate_trial(file: &Path, algorithms: &[Algorithm]) -> anyhow::Result<Vec<TrialResult>> {
    let input = read_input(file, &ReadOptions::default())?;
    if input.reference.iter().all(Option::is_none) {
        bail!("{}: no ref_q_* reference orientation", file.display());
    }
    let trial = file
        .file_name()
        .map(|n| n.to_string_lossy().trim_end_matches(".imu.csv").to_owned())
        .unwrap_or_default();
    let mut out = Vec::new();
    for &algorithm in algorithms {
        let improved = EstimatorConfig::improved(algorithm);
        let variants = [
            ("published", EstimatorConfig::published(algorithm)),
            ("improved", improved.clone()),
            (
                "impr+rej",
                EstimatorConfig {
                    acc_rejection: Some(AccRejection::default()),
                    ..improved
                },
            ),
        ];
        for (variant, base) in variants {
            let run = |use_mag: bool| {
                let config = EstimatorConfig {
                    use_mag,
                    ..base.clone()
                };
                compare(&estimate(&config, &input.samples), &input)
            };
            let Some(errors_6d) = run(false) else {
                continue;
            };
            out.push(TrialResult {
                trial: trial.clone(),
                algorithm: algorithm.name(),
                variant,
                errors_6d,
                errors_9d: if input.has_mag { run(true) } else { None },
            });
        }
    }
    Ok(out)
}

/// The evaluation as a readable table with the means per algorithm and variant.
pub fn format_table(results: &[TrialResult]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<36} {:<10} {:<9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "trial", "algorithm", "variant", "incl6D°", "DI6D rad", "incl9D°", "head9D°", "DI9D rad"
    );
    let row =
        |s: &mut String, name: &str, alg: &str, var: &str, e6: &Errors, e9: Option<&Errors>| {
            let f = |v: Option<f64>, p: usize| v.map_or("-".to_owned(), |v| format!("{v:.p$}"));
            let _ = writeln!(
                s,
                "{:<36} {:<10} {:<9} {:>9.2} {:>9.4} {:>9} {:>9} {:>9}",
                name,
                alg,
                var,
                e6.inclination_rmse_deg,
                e6.di_mean_rad,
                f(e9.map(|e| e.inclination_rmse_deg), 2),
                f(e9.map(|e| e.heading_rmse_deg), 2),
                f(e9.map(|e| e.di_mean_rad), 4),
            );
        };
    for r in results {
        row(
            &mut s,
            &r.trial,
            r.algorithm,
            r.variant,
            &r.errors_6d,
            r.errors_9d.as_ref(),
        );
    }
    let mut keys: Vec<(&str, &str)> = results.iter().map(|r| (r.algorithm, r.variant)).collect();
    keys.dedup();
    keys.sort();
    keys.dedup();
    let _ = writeln!(s);
    for (alg, var) in keys {
        let group: Vec<&TrialResult> = results
            .iter()
            .filter(|r| r.algorithm == alg && r.variant == var)
            .collect();
        let mean = |f: &dyn Fn(&TrialResult) -> Option<f64>| {
            let v: Vec<f64> = group.iter().filter_map(|r| f(r)).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let e6 = Errors {
            inclination_rmse_deg: mean(&|r| Some(r.errors_6d.inclination_rmse_deg))
                .unwrap_or(f64::NAN),
            di_mean_rad: mean(&|r| Some(r.errors_6d.di_mean_rad)).unwrap_or(f64::NAN),
            heading_rmse_deg: f64::NAN,
            total_rmse_deg: f64::NAN,
            heading_alignment_deg: 0.0,
            samples: 0,
        };
        let e9 = mean(&|r| r.errors_9d.map(|e| e.inclination_rmse_deg)).map(|incl| Errors {
            inclination_rmse_deg: incl,
            heading_rmse_deg: mean(&|r| r.errors_9d.map(|e| e.heading_rmse_deg))
                .unwrap_or(f64::NAN),
            di_mean_rad: mean(&|r| r.errors_9d.map(|e| e.di_mean_rad)).unwrap_or(f64::NAN),
            total_rmse_deg: f64::NAN,
            heading_alignment_deg: 0.0,
            samples: 0,
        });
        row(
            &mut s,
            &format!("MEAN of {} trials", group.len()),
            alg,
            var,
            &e6,
            e9.as_ref(),
        );
    }
    s
}
