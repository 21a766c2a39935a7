//! `gait noise`: the Allan deviation of every axis of a unit at rest, its noise terms, a
//! log-log plot, and the noise-model file the orientation filter reads.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use prost::Message;
use serde::Serialize;

use gait_calibration::allan::{self, AllanPoint, NoiseTerms, TauSet};
use gait_model::formats::NoiseModel;

/// Options of `gait noise`.
#[derive(clap::Args, Debug, Clone)]
pub struct NoiseArgs {
    /// A recording (.mcap: gait.v1.ImuRaw or ImuCalibrated) or an IMU CSV of a unit at rest
    pub input: PathBuf,
    /// Write the curves and noise terms as JSON here
    #[arg(long)]
    pub json: PathBuf,
    /// Draw the log-log Allan deviation plot (SVG)
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write the noise model the orientation filter reads (JSON)
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Sampling rate in Hz (default: from the time stamps)
    #[arg(long)]
    pub fs: Option<f64>,
    /// Averaging times: octave (1, 2, 4 … samples), decade (≈10 per decade plus every octave), all (every m)
    #[arg(long, default_value = "decade", value_parser = crate::options::one_of::<TauSet>(&TauSet::NAMES))]
    pub taus: TauSet,
}

/// One input channel: a name (CSV column or axis), its unit, and its samples.
pub struct Series {
    pub name: String,
    pub unit: &'static str,
    pub values: Vec<f64>,
}

#[derive(Serialize)]
struct AxisReport {
    unit: &'static str,
    tau_s: Vec<f64>,
    oadev: Vec<f64>,
    terms: Vec<usize>,
    arw: Option<f64>,
    bias_instability: Option<f64>,
    rrw: Option<f64>,
    minimum_oadev: Option<f64>,
    minimum_tau_s: Option<f64>,
    units: BTreeMap<&'static str, String>,
}

#[derive(Serialize)]
struct Report {
    sampling_rate_hz: f64,
    samples: usize,
    duration_s: f64,
    axes: BTreeMap<String, AxisReport>,
}

fn unit_names(unit: &str) -> BTreeMap<&'static str, String> {
    let mut u = BTreeMap::new();
    u.insert("arw", format!("{unit}*s^0.5"));
    u.insert("bias_instability", unit.to_owned());
    u.insert("rrw", format!("{unit}/s^0.5"));
    u
}

/// Reads the series of an IMU CSV (its columns) or of a recording (its IMU axes, in SI).
pub fn read_series(input: &Path) -> anyhow::Result<(Vec<Series>, Vec<f64>)> {
    if input.extension().is_some_and(|e| e == "mcap") {
        return read_recording(input);
    }
    let file =
        std::fs::File::open(input).with_context(|| format!("cannot open {}", input.display()))?;
    // Any rate: a long static log for an Allan deviation may be decimated (e.g. to 1 Hz).
    let mut reader = gait_io::CsvReader::new(std::io::BufReader::with_capacity(1 << 20, file))
        .with_context(|| input.display().to_string())?
        .allowing_slow_rates();
    let has_mag = reader.has_magnetometer();
    let names = [
        ("acc_x_mps2", "m/s^2"),
        ("acc_y_mps2", "m/s^2"),
        ("acc_z_mps2", "m/s^2"),
        ("gyr_x_rads", "rad/s"),
        ("gyr_y_rads", "rad/s"),
        ("gyr_z_rads", "rad/s"),
        ("mag_x_ut", "uT"),
        ("mag_y_ut", "uT"),
        ("mag_z_ut", "uT"),
    ];
    let mut series: Vec<Series> = names
        .iter()
        .take(if has_mag { 9 } else { 6 })
        .map(|(n, u)| Series {
            name: (*n).to_owned(),
            unit: u,
            values: Vec::new(),
        })
        .collect();
    let mut t = Vec::new();
    for sample in reader.by_ref() {
        let s = sample.with_context(|| input.display().to_string())?;
        t.push(s.t_s);
        let mut values = s.acc_mps2.into_iter().chain(s.gyr_radps);
        for axis in series.iter_mut().take(6) {
            axis.values.push(values.next().unwrap_or(f64::NAN));
        }
        if has_mag {
            let m = s.mag_ut.unwrap_or([f64::NAN; 3]);
            for (axis, v) in series[6..].iter_mut().zip(m) {
                axis.values.push(v);
            }
        }
    }
    // The reader skips a row with a NaN; an Allan deviation would read the samples after it one
    // period early.
    if reader.skipped_non_finite > 0 {
        bail!(
            "{}: {} row(s) with NaN or infinite values; a noise characterisation needs a gap-free record",
            input.display(),
            reader.skipped_non_finite
        );
    }
    if let Some(first) = reader.first_out_of_range {
        bail!(
            "{}: {} row(s) with a value beyond any sensor's range (the first: {first}); a noise characterisation needs a gap-free record",
            input.display(),
            reader.skipped_out_of_range
        );
    }
    Ok((series, t))
}

fn read_recording(input: &Path) -> anyhow::Result<(Vec<Series>, Vec<f64>)> {
    use gait_schemas::Stamped;
    use gait_schemas::v1::{ImuCalibrated, ImuRaw};
    let recording = gait_io::Recording::open(input)?;
    let mut raw: Vec<ImuRaw> = Vec::new();
    let mut calibrated: Vec<ImuCalibrated> = Vec::new();
    recording.visit_messages(|schema, _topic, _log_time, data| {
        match schema {
            "gait.v1.ImuRaw" => raw.push(ImuRaw::decode(data).context("undecodable ImuRaw")?),
            "gait.v1.ImuCalibrated" => {
                calibrated.push(ImuCalibrated::decode(data).context("undecodable ImuCalibrated")?)
            }
            _ => {}
        }
        Ok(())
    })?;
    let axis = |name: &str, unit: &'static str| Series {
        name: name.to_owned(),
        unit,
        values: Vec::new(),
    };
    let mut series = vec![
        axis("acc_x", "m/s^2"),
        axis("acc_y", "m/s^2"),
        axis("acc_z", "m/s^2"),
        axis("gyr_x", "rad/s"),
        axis("gyr_y", "rad/s"),
        axis("gyr_z", "rad/s"),
    ];
    let mut t = Vec::new();
    if !raw.is_empty() {
        raw.sort_by_key(|m| m.device_counter_unwrapped);
        for m in &raw {
            t.push(m.stamp_ns().unwrap_or(0) as f64 * 1e-9);
            let (a, g) = (m.acc_mps2_per_count, m.gyr_radps_per_count);
            for (s, v) in series.iter_mut().zip([
                m.acc_x as f64 * a,
                m.acc_y as f64 * a,
                m.acc_z as f64 * a,
                m.gyr_x as f64 * g,
                m.gyr_y as f64 * g,
                m.gyr_z as f64 * g,
            ]) {
                s.values.push(v);
            }
        }
    } else if !calibrated.is_empty() {
        calibrated.sort_by_key(|m| m.stamp_ns().unwrap_or(0));
        for m in &calibrated {
            t.push(m.stamp_ns().unwrap_or(0) as f64 * 1e-9);
            let (a, g) = (
                m.acc_mps2.unwrap_or_default(),
                m.gyr_radps.unwrap_or_default(),
            );
            for (s, v) in series.iter_mut().zip([a.x, a.y, a.z, g.x, g.y, g.z]) {
                s.values.push(v);
            }
        }
    } else {
        bail!(
            "{}: no gait.v1.ImuRaw or gait.v1.ImuCalibrated messages",
            input.display()
        );
    }
    // As for a CSV: one damaged message would wreck every Allan deviation.
    for (k, axis) in series.iter().enumerate() {
        let limit = if k < 3 {
            gait_io::csv::MAX_ABS_ACC_MPS2
        } else {
            gait_io::csv::MAX_ABS_GYR_RADPS
        };
        if let Some(i) = axis
            .values
            .iter()
            .position(|v| v.is_nan() || v.abs() > limit)
        {
            bail!(
                "{}: message {i} (in time order) has {} = {:e} {}, NaN or beyond any sensor's range; a noise characterisation needs a gap-free record",
                input.display(),
                axis.name,
                axis.values[i],
                axis.unit
            );
        }
    }
    Ok((series, t))
}

/// Sampling rate from time stamps: samples per second over the whole record.
fn rate_from_times(t: &[f64]) -> anyhow::Result<f64> {
    anyhow::ensure!(
        t.len() >= 3,
        "fewer than 3 samples: nothing to characterise"
    );
    let span = t[t.len() - 1] - t[0];
    anyhow::ensure!(span > 0.0, "the time stamps do not advance");
    // A gap (lost samples) would be read as if the samples after it followed on.
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let middle = steps.len() / 2;
    let typical = *steps.select_nth_unstable_by(middle, f64::total_cmp).1;
    if let Some(w) = t.windows(2).find(|w| w[1] - w[0] > 1.5 * typical) {
        bail!(
            "{:.3} s without samples at t = {:.3} s (the record steps by {:.4} s); a noise characterisation needs a gap-free record (--fs HZ takes the samples as evenly spaced)",
            w[1] - w[0],
            w[0],
            typical
        );
    }
    Ok((t.len() - 1) as f64 / span)
}

/// Runs `gait noise`; returns the per-axis terms.
pub fn run(args: &NoiseArgs) -> anyhow::Result<BTreeMap<String, NoiseTerms>> {
    for output in std::iter::once(&args.json)
        .chain(&args.plot)
        .chain(&args.model)
    {
        gait_io::files::refuse_overwriting_inputs(output, &[&args.input])?;
    }
    let (series, t) = read_series(&args.input)?;
    let fs = match args.fs {
        Some(fs) if fs.is_finite() && fs > 0.0 => fs,
        Some(fs) => bail!("--fs must be a positive rate in Hz, got {fs}"),
        None => rate_from_times(&t)?,
    };
    if args.taus == TauSet::All && t.len() > 200_000 {
        bail!(
            "--taus all on {} samples would take hours (every m costs a pass over the data); use decade or octave",
            t.len()
        );
    }
    for s in &series {
        if s.values.iter().any(|v| !v.is_finite()) {
            bail!(
                "{}: column {} has NaN or infinite values; a noise characterisation needs a gap-free record",
                args.input.display(),
                s.name
            );
        }
    }
    // One thread per axis: the machine's cores share the passes over a long record.
    let curves: Vec<Vec<AllanPoint>> = std::thread::scope(|scope| {
        let handles: Vec<_> = series
            .iter()
            .map(|s| scope.spawn(|| allan::oadev(&s.values, fs, args.taus)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_default())
            .collect()
    });
    let mut report = Report {
        sampling_rate_hz: fs,
        samples: t.len(),
        duration_s: t.len() as f64 / fs,
        axes: BTreeMap::new(),
    };
    let mut terms = BTreeMap::new();
    for (s, curve) in series.iter().zip(&curves) {
        let n = allan::noise_terms(curve);
        terms.insert(s.name.clone(), n);
        report.axes.insert(
            s.name.clone(),
            AxisReport {
                unit: s.unit,
                tau_s: curve.iter().map(|p| p.tau_s).collect(),
                oadev: curve.iter().map(|p| p.deviation).collect(),
                terms: curve.iter().map(|p| p.terms).collect(),
                arw: n.random_walk,
                bias_instability: n.bias_instability,
                rrw: n.rate_random_walk,
                minimum_oadev: n.minimum_deviation,
                minimum_tau_s: n.minimum_tau_s,
                units: unit_names(s.unit),
            },
        );
    }
    gait_io::files::write_atomically(&args.json, &serde_json::to_vec_pretty(&report)?)?;
    if let Some(plot) = &args.plot {
        crate::plot::allan_svg(plot, &series, &curves)?;
    }
    if let Some(model) = &args.model {
        gait_io::files::write_atomically(
            model,
            &serde_json::to_vec_pretty(&noise_model(fs, &series, &terms))?,
        )?;
    }
    Ok(terms)
}

/// The noise model of the orientation filter: per-sample white-noise σ of the gyroscope and
/// accelerometer (from ARW/VRW: σ = N·√fs), bias instabilities, and Madgwick's β = √(3/4)·σ_gyr.
fn noise_model(fs: f64, series: &[Series], terms: &BTreeMap<String, NoiseTerms>) -> NoiseModel {
    let mean_of = |prefix: &str, f: &dyn Fn(&NoiseTerms) -> Option<f64>| {
        let v: Vec<f64> = series
            .iter()
            .filter(|s| s.name.starts_with(prefix))
            .filter_map(|s| terms.get(&s.name).and_then(f))
            .collect();
        (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
    };
    let gyr_sigma = mean_of("gyr", &|t| t.random_walk.map(|n| n * fs.sqrt()));
    NoiseModel {
        format: Default::default(),
        sampling_rate_hz: fs,
        gyr_white_noise_radps: gyr_sigma,
        acc_white_noise_mps2: mean_of("acc", &|t| t.random_walk.map(|n| n * fs.sqrt())),
        gyr_arw_rad_per_sqrt_s: mean_of("gyr", &|t| t.random_walk),
        gyr_bias_instability_radps: mean_of("gyr", &|t| t.bias_instability),
        gyr_rrw_radps_per_sqrt_s: mean_of("gyr", &|t| t.rate_random_walk),
        acc_vrw_mps_per_sqrt_s: mean_of("acc", &|t| t.random_walk),
        acc_bias_instability_mps2: mean_of("acc", &|t| t.bias_instability),
        madgwick_beta: gyr_sigma.map(|s| (0.75f64).sqrt() * s),
        axes: terms.clone(),
    }
}
