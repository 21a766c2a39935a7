//! One input stream for every offline tool: an IMU CSV or a recording's calibrated IMU messages,
//! sample by sample in time order, in SI units and (with an axis map) body axes.
//! Over 600 lines with its unit tests, which stay beside the reader they test.
use std::path::Path;

use anyhow::{Context, bail};
use gait_model::quat::{self, Quat, Vec3};
use gait_model::{AxisMap, ImuSample};

/// Samples of an input, with the reference orientation and `movement` flag where the file has them.
#[derive(Debug, Default)]
pub struct Input {
    pub samples: Vec<ImuSample>,
    pub reference: Vec<Option<Quat>>,
    pub movement: Vec<bool>,
    pub skipped_non_finite: u64,
    pub skipped_out_of_range: u64,
    pub has_mag: bool,
}

/// How an input is read: which unit's stream, in which axes, at which rate.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// The sensor axes mapped to the body (x forward, y left, z up); the reference is dropped.
    pub axes: Option<AxisMap>,
    /// The samples numbered at this rate (their own times ignored).
    pub fs: Option<f64>,
    /// A recording of several units: the stream of this one (`gait/DEVICE/…`).
    pub device: Option<String>,
}

/// Reads an IMU CSV (shared format) or a recording's `gait.v1.ImuCalibrated` stream, as
/// `options` say.
pub fn read_input(path: &Path, options: &ReadOptions) -> anyhow::Result<Input> {
    let mut input = Input::default();
    let read = stream_input(path, options, |s| {
        input.samples.push(s.imu);
        input.reference.push(s.reference);
        input.movement.push(s.movement);
    })?;
    input.has_mag = read.has_mag;
    input.skipped_non_finite = read.skipped_non_finite;
    input.skipped_out_of_range = read.skipped_out_of_range;
    Ok(input)
}

/// One sample of an input as [`stream_input`] reads it.
#[derive(Debug, Clone, Copy)]
pub struct InputSample {
    pub imu: ImuSample,
    /// The file's reference orientation (CSV `ref_q_*`, without `axes` only).
    pub reference: Option<Quat>,
    pub movement: bool,
    /// A recording's stamp of the sample, Unix ns (what a live node sees); None for a CSV and
    /// with `fs`.
    pub stamp_ns: Option<u64>,
    /// The sample is in the pelvis's body axes (x forward, y left, z up): `axes` were given,
    /// or a recording's calibrator or import put it in them (frame `pelvis`).
    pub body_axes: bool,
}

/// What [`stream_input`] read.
#[derive(Debug, Clone, Copy, Default)]
pub struct InputSummary {
    pub samples: u64,
    pub has_mag: bool,
    pub skipped_non_finite: u64,
    /// Samples with a value beyond any sensor's range (skipped), and the first of them.
    pub skipped_out_of_range: u64,
    pub first_out_of_range: Option<crate::OutOfRange>,
    /// Messages of a recording without a time stamp (skipped: they cannot be placed).
    pub skipped_unstamped: u64,
    /// The input's own time of its first sample, which the stream puts at t = 0: a CSV's first
    /// `t_s` (0 with `fs`: row 0 is t = 0), a recording's first stamp in Unix seconds.
    pub time_origin_s: f64,
}

/// Fewer samples than this are no recording of anything (one or two rows of a CSV).
pub const MIN_SAMPLES: u64 = 3;

impl InputSummary {
    /// Samples the input held but the stream left out (each counted by its reason).
    pub fn skipped(&self) -> u64 {
        self.skipped_non_finite + self.skipped_out_of_range + self.skipped_unstamped
    }

    /// What was left out, in words, as a line (empty: nothing).
    pub fn skipped_text(&self) -> String {
        let mut parts = Vec::new();
        if self.skipped_non_finite > 0 {
            parts.push(format!(
                "{} with a NaN or infinite value",
                self.skipped_non_finite
            ));
        }
        if self.skipped_out_of_range > 0 {
            let first = self
                .first_out_of_range
                .map(|f| format!(" (the first at {f})"))
                .unwrap_or_default();
            parts.push(format!(
                "{} with a value beyond any sensor's range{first}",
                self.skipped_out_of_range
            ));
        }
        if self.skipped_unstamped > 0 {
            parts.push(format!("{} without a time stamp", self.skipped_unstamped));
        }
        if parts.is_empty() {
            String::new()
        } else {
            format!("skipped input samples: {}\n", parts.join("; "))
        }
    }

    fn check_length(&self, what: &dyn std::fmt::Display) -> anyhow::Result<()> {
        if self.samples < MIN_SAMPLES {
            let skipped = match self.skipped() {
                0 => String::new(),
                n => format!(" ({n} skipped: {})", self.skipped_text().trim_end()),
            };
            bail!(
                "{what}: {} usable sample(s){skipped}; an analysis needs a recording (at least {MIN_SAMPLES} samples, and seconds of walking to find a step)",
                self.samples,
            );
        }
        Ok(())
    }
}

/// [`read_input`] sample by sample, so memory does not grow with the input's length (a week at
/// 100 Hz is 60 million samples): a CSV row by row, a recording's IMU messages put in time order
/// through a window of 4 096–8 192 messages (a message later than that is passed on late: the
/// event detector and the parameter estimator skip it, counted). Times count from the input's
/// first sample (`InputSummary::time_origin_s`), so a log stamped in Unix time reads as one
/// stamped from its start. An error part-way ends the stream with that error.
pub fn stream_input(
    path: &Path,
    options: &ReadOptions,
    mut each: impl FnMut(InputSample),
) -> anyhow::Result<InputSummary> {
    let (axes, fs) = (options.axes.as_ref(), options.fs);
    let map = |v: [f64; 3]| {
        let v = axes.map_or(v, |a| a.apply(v));
        Vec3::new(v[0], v[1], v[2])
    };
    let mut read = InputSummary::default();
    let mut emit = |s: InputSample, read: &mut InputSummary| {
        read.samples += 1;
        each(s);
    };
    if path.extension().is_some_and(|e| e == "mcap") {
        use prost::Message;
        let recording = crate::Recording::open(path)?;
        // Messages are logged as they arrived: put them in time order through a window
        // (bounded memory for a recording of any length) rather than all at once.
        const WINDOW: usize = 4096;
        /// What a sample needs of its message (decoded into one reused message: no
        /// allocation per sample).
        #[derive(Clone, Copy)]
        struct Pending {
            stamp: u64,
            acc: [f64; 3],
            gyr: [f64; 3],
            mag: Option<[f64; 3]>,
            body_axes: bool,
        }
        let mut pending: Vec<Pending> = Vec::with_capacity(2 * WINDOW);
        let mut t0: Option<u64> = None;
        let mut emit_sorted = |pending: &mut Vec<Pending>, keep: usize, read: &mut InputSummary| {
            pending.sort_by_key(|m| m.stamp);
            let n = pending.len().saturating_sub(keep);
            for m in pending.drain(..n) {
                read.has_mag |= m.mag.is_some();
                let t0 = *t0.get_or_insert_with(|| {
                    read.time_origin_s = m.stamp as f64 * 1e-9;
                    m.stamp
                });
                let imu = ImuSample {
                    // --fs numbers the messages instead.
                    t_s: fs.map_or(m.stamp.saturating_sub(t0) as f64 * 1e-9, |fs| {
                        read.samples as f64 / fs
                    }),
                    acc: map(m.acc),
                    gyr: map(m.gyr),
                    mag: m.mag.map(map),
                };
                let sample = InputSample {
                    imu,
                    stamp_ns: fs.is_none().then_some(m.stamp),
                    reference: None,
                    movement: true,
                    body_axes: axes.is_some() || m.body_axes,
                };
                emit(sample, read);
            }
        };
        // The fields a sample needs, decoded into one reused view.
        let mut message = gait_schemas::views::ImuSampleView::default();
        let v = |v: Option<gait_schemas::foxglove::Vector3>| {
            let v = v.unwrap_or_default();
            [v.x, v.y, v.z]
        };
        // One unit's stream: a recording of several units (one recorder for a whole lab) would
        // otherwise interleave their samples into one nonsense walk. `device` picks the unit.
        let mut unit_topic: Option<String> = None;
        let mut other_units: std::collections::BTreeSet<String> = Default::default();
        recording.visit_messages(|schema, topic, _log_time, data| {
            if schema != "gait.v1.ImuCalibrated" {
                return Ok(());
            }
            // The given unit's stream, else the first one met.
            let wanted = options
                .device
                .as_deref()
                .is_none_or(|device| device_of(topic) == Some(device))
                && unit_topic.as_deref().is_none_or(|t| t == topic);
            if !wanted {
                // Looked up first: no string allocated for each of the other units' messages.
                if !other_units.contains(topic) {
                    other_units.insert(topic.to_owned());
                }
                return Ok(());
            }
            if unit_topic.is_none() {
                unit_topic = Some(topic.to_owned());
            }
            // Cleared in place: the frame keeps its buffer. A message without a header then
            // reads as one with an empty header: no stamp, no frame.
            message.reset();
            message
                .merge(data)
                .with_context(|| format!("{}: undecodable ImuCalibrated", path.display()))?;
            // A sample without a time cannot be placed: skipped, counted.
            let Some(stamp) = message.stamp_ns() else {
                read.skipped_unstamped += 1;
                return Ok(());
            };
            let (acc, gyr) = (v(message.acc_mps2), v(message.gyr_radps));
            let mag = message.has_mag.then(|| v(message.mag_ut));
            if !acc
                .iter()
                .chain(&gyr)
                .chain(mag.iter().flatten())
                .all(|x| x.is_finite())
            {
                read.skipped_non_finite += 1;
                return Ok(());
            }
            if let Some((column, value)) = crate::csv::out_of_range(&acc, &gyr, mag.as_ref()) {
                read.skipped_out_of_range += 1;
                read.first_out_of_range.get_or_insert(crate::OutOfRange {
                    place: "message stamped (ns)",
                    at: stamp,
                    column,
                    value,
                });
                return Ok(());
            }
            let body_axes = message.in_body_axes();
            pending.push(Pending {
                stamp,
                acc,
                gyr,
                mag,
                body_axes,
            });
            if pending.len() >= 2 * WINDOW {
                emit_sorted(&mut pending, WINDOW, &mut read);
            }
            Ok(())
        })?;
        match (&options.device, unit_topic) {
            (Some(device), None) => bail!(
                "{}: no IMU stream of unit {device} (units here: {})",
                path.display(),
                units_text(&other_units)
            ),
            (None, Some(unit)) if !other_units.is_empty() => {
                other_units.insert(unit);
                bail!(
                    "{}: the IMU streams of several units ({}): give the one to analyse with --device ID",
                    path.display(),
                    units_text(&other_units)
                )
            }
            _ => {}
        }
        emit_sorted(&mut pending, 0, &mut read);
        if read.samples == 0 && read.skipped() == 0 {
            bail!(
                "{}: no gait.v1.ImuCalibrated messages (record the calibrator's output, or import the CSV with `gait import`)",
                path.display()
            );
        }
        read.check_length(&path.display())?;
        return Ok(read);
    }
    // `-`: an IMU CSV on standard input.
    let source: Box<dyn std::io::Read> = if crate::files::is_stdio(path) {
        Box::new(std::io::stdin().lock())
    } else {
        Box::new(
            std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?,
        )
    };
    let buffered = std::io::BufReader::with_capacity(1 << 20, source);
    let mut reader = match fs {
        Some(fs) => crate::CsvReader::numbered(buffered, fs),
        None => crate::CsvReader::new(buffered),
    }
    .with_context(|| path.display().to_string())?;
    read.has_mag = reader.has_magnetometer();
    // Numbered rows start at 0 whether or not row 0 was readable.
    let mut origin = fs.map(|_| 0.0);
    for sample in reader.by_ref() {
        let s = sample.with_context(|| path.display().to_string())?;
        let origin = *origin.get_or_insert(s.t_s);
        let imu = ImuSample {
            t_s: s.t_s - origin,
            acc: map(s.acc_mps2),
            gyr: map(s.gyr_radps),
            mag: s.mag_ut.map(map),
        };
        let sample = InputSample {
            imu,
            stamp_ns: None,
            reference: s.ref_q.filter(|_| axes.is_none()).map(quat::from_array),
            movement: s.movement.unwrap_or(true),
            body_axes: axes.is_some(),
        };
        emit(sample, &mut read);
    }
    read.skipped_non_finite = reader.skipped_non_finite;
    read.skipped_out_of_range = reader.skipped_out_of_range;
    read.first_out_of_range = reader.first_out_of_range;
    read.time_origin_s = origin.unwrap_or(0.0);
    read.check_length(&path.display())?;
    Ok(read)
}

/// The unit a recorded stream's key names: `gait/DEVICE/imu/calibrated` → DEVICE.
fn device_of(topic: &str) -> Option<&str> {
    let mut parts = topic.split('/');
    match (parts.next(), parts.next()) {
        (Some("gait"), Some(device)) => Some(device),
        _ => None,
    }
}

/// `lb01 (gait/lb01/imu/calibrated), …`: the units of IMU streams, for a message.
fn units_text(topics: &std::collections::BTreeSet<String>) -> String {
    if topics.is_empty() {
        return "none".into();
    }
    topics
        .iter()
        .map(|t| match device_of(t) {
            Some(device) => format!("{device} ({t})"),
            None => t.clone(),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// IMU samples given as arrays (the Python package's input): the accelerometer (m/s²) and
/// gyroscope (rad/s), optionally the magnetometer (µT), with times `t` in seconds or a rate `fs`
/// (sample n at n / fs).
#[derive(Debug, Clone, Copy)]
pub struct Arrays<'a> {
    pub t: Option<&'a [f64]>,
    pub fs: Option<f64>,
    pub acc: &'a [[f64; 3]],
    pub gyr: &'a [[f64; 3]],
    pub mag: Option<&'a [[f64; 3]]>,
}

/// [`stream_input`] for [`Arrays`], with an IMU CSV's checks: a sample with a non-finite value
/// is skipped and counted, times must increase, and the units are checked as a CSV's columns are
/// (the same messages), so the same samples give the same analysis as `gait analyze` of a CSV.
pub fn stream_arrays(
    input: &Arrays,
    axes: Option<&AxisMap>,
    mut each: impl FnMut(InputSample),
) -> anyhow::Result<InputSummary> {
    use crate::csv::{CsvError, UnitCheck};
    let n = input.acc.len();
    if input.gyr.len() != n || input.t.is_some_and(|t| t.len() != n) {
        return Err(CsvError::Arrays(format!(
            "acc has {n} samples, gyr {}{}: give as many of each",
            input.gyr.len(),
            input
                .t
                .map_or(String::new(), |t| format!(", t {}", t.len()))
        ))
        .into());
    }
    if input.mag.is_some_and(|m| m.len() != n) {
        return Err(CsvError::Arrays(format!("acc has {n} samples but mag another number")).into());
    }
    let fs = match (input.t, input.fs) {
        (Some(_), Some(_)) => {
            return Err(
                CsvError::Arrays("give the times t or the rate fs, not both".into()).into(),
            );
        }
        (None, None) => {
            return Err(CsvError::Arrays("give the times t (s) or the rate fs (Hz)".into()).into());
        }
        (None, Some(fs)) if !(fs.is_finite() && fs > 0.0) => {
            return Err(
                CsvError::Arrays(format!("fs {fs}: a rate is a positive number of Hz")).into(),
            );
        }
        (_, fs) => fs,
    };
    let map = |v: [f64; 3]| {
        let v = axes.map_or(v, |a| a.apply(v));
        Vec3::new(v[0], v[1], v[2])
    };
    let mut units = UnitCheck::new(fs.is_some());
    let mut read = InputSummary {
        has_mag: input.mag.is_some(),
        ..InputSummary::default()
    };
    let mut previous: Option<f64> = None;
    let mut origin = fs.map(|_| 0.0);
    for i in 0..n {
        let t = match (input.t, fs) {
            (Some(t), _) => t[i],
            (None, Some(fs)) => i as f64 / fs,
            (None, None) => unreachable!("checked above"),
        };
        let mag = input
            .mag
            .map(|m| m[i])
            .filter(|m| m.iter().all(|x| x.is_finite()));
        let (acc, gyr) = (input.acc[i], input.gyr[i]);
        if !(t.is_finite() && acc.iter().chain(&gyr).all(|x| x.is_finite())) {
            read.skipped_non_finite += 1;
            continue;
        }
        if let Some(reason) = crate::csv::time_fault(t) {
            return Err(CsvError::Arrays(format!("sample {i}: {reason}")).into());
        }
        if let Some((column, value)) = crate::csv::out_of_range(&acc, &gyr, mag.as_ref()) {
            read.skipped_out_of_range += 1;
            read.first_out_of_range.get_or_insert(crate::OutOfRange {
                place: "sample",
                at: i as u64,
                column,
                value,
            });
            continue;
        }
        if let Some(previous) = previous
            && t <= previous
        {
            return Err(CsvError::SampleTimeNotIncreasing {
                index: i,
                t,
                previous,
            }
            .into());
        }
        previous = Some(t);
        let sample = crate::CsvSample {
            t_s: t,
            acc_mps2: acc,
            gyr_radps: gyr,
            mag_ut: mag,
            ref_q: None,
            movement: None,
        };
        units.push(&sample)?;
        let origin = *origin.get_or_insert(t);
        read.samples += 1;
        each(InputSample {
            stamp_ns: None,
            imu: ImuSample {
                t_s: t - origin,
                acc: map(acc),
                gyr: map(gyr),
                mag: mag.map(map),
            },
            reference: None,
            movement: true,
            body_axes: axes.is_some(),
        });
    }
    units.decide()?;
    read.time_origin_s = origin.unwrap_or(0.0);
    read.check_length(&"the arrays")?;
    Ok(read)
}

/// [`stream_input`] with the reading (decompression, decoding, ordering) on a thread of its own,
/// handing samples over in batches: the caller's analysis and the reading overlap on two cores.
/// The same samples in the same order as [`stream_input`].
pub fn stream_input_threaded(
    path: &Path,
    options: &ReadOptions,
    mut each: impl FnMut(InputSample),
) -> anyhow::Result<InputSummary> {
    const BATCH: usize = 4096;
    let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<InputSample>>(4);
    let (path, options) = (path.to_owned(), options.clone());
    let reader = std::thread::Builder::new()
        .name("gait-reader".into())
        .spawn(move || {
            let mut batch = Vec::with_capacity(BATCH);
            let summary = stream_input(&path, &options, |s| {
                batch.push(s);
                if batch.len() == BATCH {
                    // A closed channel means the caller stopped: nothing more to hand over.
                    let _ = tx.send(std::mem::replace(&mut batch, Vec::with_capacity(BATCH)));
                }
            });
            if !batch.is_empty() {
                let _ = tx.send(batch);
            }
            summary
        })?;
    for batch in rx {
        for s in batch {
            each(s);
        }
    }
    reader
        .join()
        .map_err(|_| anyhow::anyhow!("the reader thread failed"))?
}

#[cfg(test)]
mod tests {
    use super::*;
    use gait_schemas::time::timestamp_from_ns;
    use gait_schemas::v1::{Header, ImuCalibrated};
    use prost::Message;

    /// A recording whose IMU messages were logged slightly out of order (every pair swapped, as
    /// a burst can deliver them) is read in time order, one sample per message.
    #[test]
    fn a_recording_is_read_in_time_order() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let mut w = crate::RecordingWriter::create(&path, &Default::default()).unwrap();
        let n = 20_000u64;
        for i in 0..n {
            let k = i ^ 1; // 1, 0, 3, 2, …
            let stamp = 1_700_000_000_000_000_000 + k * 10_000_000;
            let m = ImuCalibrated {
                header: Some(Header {
                    stamp: Some(timestamp_from_ns(stamp)),
                    ..Default::default()
                }),
                acc_mps2: Some(gait_schemas::foxglove::Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 9.81,
                }),
                gyr_radps: Some(Default::default()),
                ..Default::default()
            };
            let topic = "gait/lb01/imu_calibrated";
            w.write(
                topic,
                "gait.v1.ImuCalibrated",
                0,
                stamp,
                stamp,
                &m.encode_to_vec(),
            )
            .unwrap();
        }
        w.finish().unwrap();
        let input = read_input(&path, &ReadOptions::default()).unwrap();
        assert_eq!(input.samples.len() as u64, n);
        for (i, s) in input.samples.iter().enumerate() {
            assert!((s.t_s - i as f64 * 0.01).abs() < 1e-9, "{i}: {}", s.t_s);
        }
    }

    #[test]
    fn a_csv_stamped_in_unix_time_counts_from_its_first_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("unix.imu.csv");
        let mut text =
            String::from("t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n");
        for i in 0..200 {
            let t = 1_765_000_000.5 + i as f64 * 0.01;
            text.push_str(&format!("{t:.3},0,0,9.81,0,0,0\n"));
        }
        std::fs::write(&path, text).unwrap();
        let mut times = Vec::new();
        let read = stream_input(&path, &ReadOptions::default(), |s| times.push(s.imu.t_s)).unwrap();
        assert_eq!(read.time_origin_s, 1_765_000_000.5);
        assert_eq!(times.len(), 200);
        for (i, t) in times.iter().enumerate() {
            assert!((t - i as f64 * 0.01).abs() < 1e-6, "{i}: {t}");
        }
        // Numbered rows are at n / fs from row 0.
        let read = stream_input(
            &path,
            &ReadOptions {
                fs: Some(100.0),
                ..ReadOptions::default()
            },
            |_| {},
        )
        .unwrap();
        assert_eq!(read.time_origin_s, 0.0);
    }

    #[test]
    fn one_or_two_rows_are_no_recording() {
        let dir = tempfile::tempdir().unwrap();
        let head = "t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n";
        for rows in 1..=2 {
            let path = dir.path().join(format!("{rows}.imu.csv"));
            let body: String = (0..rows)
                .map(|i| format!("0.0{i},0,0,9.81,0,0,0\n"))
                .collect();
            std::fs::write(&path, format!("{head}{body}")).unwrap();
            let err = stream_input(&path, &ReadOptions::default(), |_| {}).unwrap_err();
            assert!(
                format!("{err:#}").contains(&format!("{rows} usable sample(s)")),
                "{err:#}"
            );
        }
    }

    #[test]
    fn skipped_samples_are_said_in_words() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("spike.imu.csv");
        let mut text =
            String::from("t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n");
        for i in 0..100 {
            let acc_z = if i == 40 { "1e308" } else { "9.81" };
            text.push_str(&format!("{},0,0,{acc_z},0,0,0\n", i as f64 * 0.01));
        }
        std::fs::write(&path, text).unwrap();
        let read = stream_input(&path, &ReadOptions::default(), |_| {}).unwrap();
        assert_eq!((read.samples, read.skipped_out_of_range), (99, 1));
        assert_eq!(
            read.skipped_text(),
            "skipped input samples: 1 with a value beyond any sensor's range (the first at line 42: acc_z_mps2 = 1e308)\n"
        );
    }

    #[test]
    fn a_recording_of_several_units_is_read_one_unit_at_a_time() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lab.mcap");
        let mut w = crate::RecordingWriter::create(&path, &Default::default()).unwrap();
        for i in 0..300u64 {
            for device in ["lb01", "lb02"] {
                let stamp = 1_700_000_000_000_000_000 + i * 10_000_000;
                let m = ImuCalibrated {
                    header: Some(Header {
                        stamp: Some(timestamp_from_ns(stamp)),
                        ..Default::default()
                    }),
                    acc_mps2: Some(gait_schemas::foxglove::Vector3 {
                        x: 0.0,
                        y: 0.0,
                        // The units told apart by what they measure.
                        z: if device == "lb02" { 9.81 + 0.5 } else { 9.81 },
                    }),
                    gyr_radps: Some(Default::default()),
                    ..Default::default()
                };
                let topic = format!("gait/{device}/imu/calibrated");
                w.write(
                    &topic,
                    "gait.v1.ImuCalibrated",
                    0,
                    stamp,
                    stamp,
                    &m.encode_to_vec(),
                )
                .unwrap();
            }
        }
        w.finish().unwrap();
        let err = format!(
            "{:#}",
            read_input(&path, &ReadOptions::default()).unwrap_err()
        );
        assert!(
            err.contains("several units (lb01 (gait/lb01/imu/calibrated), lb02 (gait/lb02/imu/calibrated)): give the one to analyse with --device ID"),
            "{err}"
        );
        let unit = |device: &str| ReadOptions {
            device: Some(device.into()),
            ..ReadOptions::default()
        };
        let lb02 = read_input(&path, &unit("lb02")).unwrap();
        assert_eq!(lb02.samples.len(), 300);
        assert!(lb02.samples.iter().all(|s| s.acc.z == 9.81 + 0.5));
        let lb01 = read_input(&path, &unit("lb01")).unwrap();
        assert!(lb01.samples.iter().all(|s| s.acc.z == 9.81));
        let err = format!("{:#}", read_input(&path, &unit("lb03")).unwrap_err());
        assert!(
            err.contains("no IMU stream of unit lb03 (units here: lb01 (gait/lb01/imu/calibrated), lb02 (gait/lb02/imu/calibrated))"),
            "{err}"
        );
    }
}
