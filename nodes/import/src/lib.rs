//! Import of IMU CSV files (the format of `shared/data/README.md`) into the graph: to an MCAP
//! recording (`gait import FILE -o OUT.mcap`) or live onto the bus (`--publish`).
//!
//! The imported samples are already in SI units, so they become `gait.v1.ImuCalibrated` on
//! `gait/<device>/imu/calibrated`, in body axes when `--axes` says how the sensor was mounted
//! (header.frame_id = "pelvis"), else in sensor axes (frame_id = "imu").

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use gait_io::{CsvError, CsvReader, CsvSample, RecordingWriter, WriterOptions};
use gait_model::AxisMap;
use gait_runtime::{BusArgs, Node, Pacer, keys};
use gait_schemas::Stamped;
use gait_schemas::foxglove::Vector3;
use gait_schemas::time::timestamp_from_ns;
use gait_schemas::topics::IMU_CALIBRATED;
use gait_schemas::v1::{Header, ImuCalibrated, ImuFlag};
use prost::{Message, Name};

/// Turns CSV samples into bus messages (sans-IO: the same code writes files and publishes live).
#[derive(Debug, Clone)]
pub struct SampleConverter {
    pub device: String,
    pub axes: Option<AxisMap>,
    /// Unix-epoch ns of t_s = 0.
    pub start_ns: u64,
    next_index: u64,
}

fn vector(v: [f64; 3]) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

impl SampleConverter {
    pub fn new(device: &str, axes: Option<AxisMap>, start_ns: u64) -> Self {
        SampleConverter {
            device: device.to_owned(),
            axes,
            start_ns,
            next_index: 0,
        }
    }

    pub fn convert(&mut self, sample: &CsvSample) -> ImuCalibrated {
        let index = self.next_index;
        self.next_index += 1;
        // With --fs the reader numbered the rows.
        let t_s = sample.t_s;
        let map = |v: [f64; 3]| match &self.axes {
            Some(axes) => axes.apply(v),
            None => v,
        };
        let stamp_ns = self
            .start_ns
            .saturating_add_signed((t_s * 1e9).round() as i64);
        ImuCalibrated {
            header: Some(Header {
                stamp: Some(timestamp_from_ns(stamp_ns)),
                seq: index,
                device_id: self.device.clone(),
                frame_id: if self.axes.is_some() { "pelvis" } else { "imu" }.to_owned(),
            }),
            acc_mps2: Some(vector(map(sample.acc_mps2))),
            gyr_radps: Some(vector(map(sample.gyr_radps))),
            has_mag: sample.mag_ut.is_some(),
            mag_ut: sample.mag_ut.map(|m| vector(map(m))),
            source_seq: index,
            flags: ImuFlag::Imported as u32,
            ..Default::default()
        }
    }
}

/// Options of `gait import`.
#[derive(clap::Args, Debug, Clone)]
pub struct ImportArgs {
    /// IMU CSV file (t_s, acc_*_mps2, gyr_*_rads[, mag_*_ut])
    pub input: PathBuf,
    /// Output recording (.mcap); written as OUT.part and renamed when complete
    #[arg(short, long, required_unless_present = "publish")]
    pub output: Option<PathBuf>,
    /// Sampling rate in Hz: row n of the file is stamped n/fs, and no t_s column is needed
    /// (default: the file's t_s column)
    #[arg(long)]
    pub fs: Option<f64>,
    /// Where each sensor axis points in the body (x forward, y left, z up), e.g. x=up,y=right,z=forward
    #[arg(long)]
    pub axes: Option<AxisMap>,
    /// Opaque device id (keys gait/<device>/...)
    #[arg(long, env = "GAIT_DEVICE", default_value = "lb01")]
    pub device: String,
    /// UTC time of t_s = 0 (RFC 3339, e.g. 2024-03-01T10:00:00Z) [default: now]
    #[arg(long)]
    pub start_time: Option<String>,
    /// Publish on the bus instead of (or as well as) writing a file
    #[arg(long)]
    pub publish: bool,
    /// With --publish: speed factor (1 = real time, 0 = as fast as possible)
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Replace the output file if it exists
    #[arg(long)]
    pub overwrite: bool,
    #[command(flatten)]
    pub bus: BusArgs,
}

/// What an import produced.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportSummary {
    pub samples: u64,
    pub skipped_non_finite: u64,
    /// Rows with a value beyond any sensor's range, and the first of them.
    pub skipped_out_of_range: u64,
    pub first_out_of_range: Option<gait_io::OutOfRange>,
    pub duration_s: f64,
    /// From the median interval between samples: a pause in the recording does not lower it.
    pub sampling_rate_hz: f64,
    /// Intervals longer than 1.5 sampling periods, and the longest of them (s).
    pub gaps: u64,
    pub longest_gap_s: f64,
    pub output: Option<PathBuf>,
}

impl std::fmt::Display for ImportSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} samples, {:.2} s at {:.2} Hz",
            self.samples, self.duration_s, self.sampling_rate_hz
        )?;
        if self.gaps > 0 {
            write!(
                f,
                "; {} gap(s) in the time stamps, the longest {:.2} s",
                self.gaps, self.longest_gap_s
            )?;
        }
        if self.skipped_non_finite > 0 {
            write!(
                f,
                "; {} rows skipped (NaN or infinite values)",
                self.skipped_non_finite
            )?;
        }
        if self.skipped_out_of_range > 0 {
            write!(
                f,
                "; {} rows skipped (a value beyond any sensor's range",
                self.skipped_out_of_range
            )?;
            if let Some(first) = self.first_out_of_range {
                write!(f, ", the first at {first}")?;
            }
            write!(f, ")")?;
        }
        if let Some(path) = &self.output {
            write!(f, " -> {}", path.display())?;
        }
        Ok(())
    }
}

fn parse_start(start: Option<&str>) -> anyhow::Result<u64> {
    let time = match start {
        Some(s) => chrono::DateTime::parse_from_rfc3339(s)
            .with_context(|| {
                format!("--start-time `{s}` is not RFC 3339 (e.g. 2024-03-01T10:00:00Z)")
            })?
            .with_timezone(&chrono::Utc),
        None => chrono::Utc::now(),
    };
    let ns = time
        .timestamp_nanos_opt()
        .filter(|&ns| ns > 0)
        .context("--start-time must be after 1970")?;
    Ok(ns as u64)
}

fn open_csv(path: &Path, fs: Option<f64>) -> anyhow::Result<CsvReader<BufReader<File>>> {
    let file = File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    match fs {
        Some(fs) => CsvReader::numbered(BufReader::new(file), fs),
        None => CsvReader::new(BufReader::new(file)),
    }
    .with_context(|| format!("{}", path.display()))
}

/// Runs `gait import`.
pub async fn run(args: ImportArgs) -> anyhow::Result<ImportSummary> {
    if let Some(fs) = args.fs
        && !(fs.is_finite() && fs > 0.0)
    {
        bail!("--fs must be a positive sampling rate in Hz, got {fs}");
    }
    keys::check_device_id(&args.device)?;
    let start_ns = parse_start(args.start_time.as_deref())?;
    let mut summary = None;
    if let Some(output) = &args.output {
        gait_io::files::refuse_overwriting_inputs(output, &[&args.input])?;
        summary = Some(import_to_mcap(&args, output, start_ns)?);
    }
    if args.publish {
        summary = Some(publish(&args, start_ns).await?);
        if let (Some(s), Some(output)) = (summary.as_mut(), &args.output) {
            s.output = Some(output.clone());
        }
    }
    summary.context("nothing to do: give -o OUT.mcap and/or --publish")
}

struct Stats {
    samples: u64,
    first_t: Option<f64>,
    last_t: f64,
    /// The first intervals between samples, whose median is the sampling period; then the
    /// intervals longer than 1.5 of it (memory stays bounded for a file of any length).
    intervals: Vec<f64>,
    period: Option<f64>,
    later_gaps: u64,
    later_longest_gap: f64,
}

impl Stats {
    /// Intervals the sampling period is the median of.
    const PERIOD_FROM: usize = 1000;

    fn new() -> Self {
        Stats {
            samples: 0,
            first_t: None,
            last_t: 0.0,
            intervals: Vec::new(),
            period: None,
            later_gaps: 0,
            later_longest_gap: 0.0,
        }
    }
    fn add(&mut self, m: &ImuCalibrated, start_ns: u64) {
        let t = m
            .stamp_ns()
            .map_or(0.0, |ns| ns.saturating_sub(start_ns) as f64 * 1e-9);
        self.add_time(t);
    }
    fn add_time(&mut self, t: f64) {
        if self.first_t.is_some() {
            let dt = t - self.last_t;
            match self.period {
                Some(period) if dt > 1.5 * period => {
                    self.later_gaps += 1;
                    self.later_longest_gap = self.later_longest_gap.max(dt);
                }
                Some(_) => {}
                None => {
                    self.intervals.push(dt);
                    if self.intervals.len() == Self::PERIOD_FROM {
                        self.period = Some(median(&self.intervals));
                    }
                }
            }
        }
        self.first_t.get_or_insert(t);
        self.last_t = t;
        self.samples += 1;
    }
    fn summary<R: std::io::Read>(
        &self,
        reader: &gait_io::CsvReader<R>,
        output: Option<PathBuf>,
    ) -> ImportSummary {
        let duration_s = self.last_t - self.first_t.unwrap_or(0.0);
        let period = self
            .period
            .or_else(|| (!self.intervals.is_empty()).then(|| median(&self.intervals)));
        let first_gaps = || {
            self.intervals
                .iter()
                .filter(move |&&dt| period.is_some_and(|p| dt > 1.5 * p))
        };
        ImportSummary {
            samples: self.samples,
            skipped_non_finite: reader.skipped_non_finite,
            skipped_out_of_range: reader.skipped_out_of_range,
            first_out_of_range: reader.first_out_of_range,
            duration_s,
            sampling_rate_hz: period.filter(|p| *p > 0.0).map_or(0.0, |p| 1.0 / p),
            gaps: self.later_gaps + first_gaps().count() as u64,
            longest_gap_s: first_gaps().copied().fold(self.later_longest_gap, f64::max),
            output,
        }
    }
}

fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted[sorted.len() / 2]
}

/// Writes the CSV as a recording. On any error the partial output is removed.
pub fn import_to_mcap(
    args: &ImportArgs,
    output: &Path,
    start_ns: u64,
) -> anyhow::Result<ImportSummary> {
    let mut reader = open_csv(&args.input, args.fs)?;
    let options = WriterOptions {
        overwrite: args.overwrite,
        ..Default::default()
    };
    let mut writer = RecordingWriter::create(output, &options)?;
    let mut converter = SampleConverter::new(&args.device, args.axes, start_ns);
    let topic = IMU_CALIBRATED.key(&args.device);
    let schema = ImuCalibrated::full_name();
    let mut stats = Stats::new();
    let result: anyhow::Result<()> = (|| {
        for sample in reader.by_ref() {
            let sample = sample.with_context(|| args.input.display().to_string())?;
            let message = converter.convert(&sample);
            stats.add(&message, start_ns);
            let stamp = message.stamp_ns().unwrap_or(start_ns).max(1);
            let seq = message.header.as_ref().map_or(0, |h| h.seq) as u32;
            writer.write(&topic, &schema, seq, stamp, stamp, &message.encode_to_vec())?;
        }
        if stats.samples == 0 {
            return Err(CsvError::Empty).with_context(|| args.input.display().to_string());
        }
        // One or two rows have no sampling rate to speak of: no recording of anything.
        if stats.samples < gait_io::input::MIN_SAMPLES {
            bail!(
                "{}: {} usable sample(s); a recording needs at least {} (its sampling rate comes from the intervals between them)",
                args.input.display(),
                stats.samples,
                gait_io::input::MIN_SAMPLES
            );
        }
        Ok(())
    })();
    if let Err(e) = result {
        writer.abandon();
        return Err(e);
    }
    let summary = stats.summary(&reader, Some(output.to_owned()));
    let mut session = BTreeMap::new();
    session.insert("session_id".to_owned(), uuid::Uuid::new_v4().to_string());
    session.insert("device_id".to_owned(), args.device.clone());
    session.insert(
        "start_time".to_owned(),
        chrono::DateTime::from_timestamp_nanos(start_ns as i64).to_rfc3339(),
    );
    session.insert("source".to_owned(), "imu-csv import".to_owned());
    session.insert("samples".to_owned(), summary.samples.to_string());
    session.insert(
        "skipped_non_finite_rows".to_owned(),
        summary.skipped_non_finite.to_string(),
    );
    session.insert(
        "skipped_out_of_range_rows".to_owned(),
        summary.skipped_out_of_range.to_string(),
    );
    session.insert(
        "sampling_rate_hz".to_owned(),
        format!("{:.3}", summary.sampling_rate_hz),
    );
    session.insert("time_gaps".to_owned(), summary.gaps.to_string());
    session.insert(
        "axes".to_owned(),
        args.axes
            .map_or("sensor axes (no --axes)".to_owned(), |a| a.to_string()),
    );
    let mut software = BTreeMap::new();
    software.insert("name".to_owned(), "gait-lab".to_owned());
    software.insert("version".to_owned(), gait_runtime::VERSION.to_owned());
    let finish = writer
        .write_metadata("session", session)
        .and_then(|_| writer.write_metadata("software", software));
    if let Err(e) = finish {
        writer.abandon();
        return Err(e.into());
    }
    writer.finish()?;
    Ok(summary)
}

/// Publishes the CSV on `gait/<device>/imu/calibrated` at `--rate` times real time.
async fn publish(args: &ImportArgs, start_ns: u64) -> anyhow::Result<ImportSummary> {
    let mut reader = open_csv(&args.input, args.fs)?;
    let node = Node::open("import", &args.device, &args.bus).await?;
    let mut publisher = node.publisher::<ImuCalibrated>(IMU_CALIBRATED).await?;
    let _status = node.start_status().await?;
    let mut converter = SampleConverter::new(&args.device, args.axes, start_ns);
    let mut pacer = Pacer::new(args.rate);
    let mut stats = Stats::new();
    let shutdown = gait_runtime::shutdown_signal();
    tokio::pin!(shutdown);
    for sample in reader.by_ref() {
        let sample = sample.with_context(|| args.input.display().to_string())?;
        let mut message = converter.convert(&sample);
        let stamp = message.stamp_ns().unwrap_or(start_ns);
        tokio::select! {
            _ = &mut shutdown => break,
            _ = pacer.wait(stamp) => {}
        }
        stats.add(&message, start_ns);
        publisher.put(&mut message).await?;
    }
    // Let the last messages leave the transmit queue before the session closes.
    tokio::time::sleep(std::time::Duration::from_millis(500)).await;
    let _ = node.close().await;
    Ok(stats.summary(&reader, None))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary_of(times: impl IntoIterator<Item = f64>) -> ImportSummary {
        let mut stats = Stats::new();
        for t in times {
            stats.add_time(t);
        }
        let reader = gait_io::CsvReader::new(std::io::Cursor::new(
            "t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n",
        ))
        .unwrap();
        stats.summary(&reader, None)
    }

    /// A pause (a day, here) is reported as a gap; the rate stays the sampling's, not the
    /// samples over the whole span (0.014 Hz for this file before).
    #[test]
    fn the_rate_is_the_sampling_s_and_a_pause_is_a_gap() {
        let before = (0..1000).map(|i| i as f64 * 0.01);
        let after = (0..1500).map(|i| 86_400.0 + i as f64 * 0.01);
        let s = summary_of(before.chain(after));
        assert!((s.sampling_rate_hz - 100.0).abs() < 1e-6, "{s}");
        assert_eq!(s.gaps, 1, "{s}");
        assert!((s.longest_gap_s - (86_400.0 - 9.99)).abs() < 1e-6, "{s}");
        assert!(
            s.to_string()
                .contains("1 gap(s) in the time stamps, the longest 86390.01 s")
        );
        // A gap among the first intervals (before the period is known) counts as well.
        let s = summary_of((0..50).map(|i| i as f64 * 0.01).chain([3.0, 3.01, 3.02]));
        assert_eq!((s.gaps, s.sampling_rate_hz.round()), (1, 100.0), "{s}");
        // Regular sampling: no gap.
        let s = summary_of((0..5000).map(|i| i as f64 / 238.0));
        assert_eq!(s.gaps, 0);
        assert!((s.sampling_rate_hz - 238.0).abs() < 1e-6);
    }
}
