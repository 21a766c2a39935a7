//! Reader of the shared IMU CSV format: one header line, one row per sample, columns
//! `t_s, acc_{x,y,z}_mps2, gyr_{x,y,z}_rads` and optionally `mag_{x,y,z}_ut`; other columns
//! `ref_q_{w,x,y,z}` (reference orientation, sensor -> earth) and `movement` are read when present;
//! other columns are ignored.
//! Over 600 lines with its unit tests (a third of the file), which stay beside the checks they test.
use std::io::Read;

/// One sample of an IMU CSV, in the file's sensor axes and SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CsvSample {
    pub t_s: f64,
    pub acc_mps2: [f64; 3],
    pub gyr_radps: [f64; 3],
    pub mag_ut: Option<[f64; 3]>,
    /// Reference orientation (w, x, y, z), sensor -> earth; None where the file has none or NaN.
    pub ref_q: Option<[f64; 4]>,
    /// The file's `movement` flag (BROAD: samples that count in the error metrics).
    pub movement: Option<bool>,
}

#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    #[error(
        "missing column(s) {missing}; an IMU CSV needs t_s, acc_x_mps2, acc_y_mps2, acc_z_mps2, gyr_x_rads, gyr_y_rads, gyr_z_rads (found: {found}); where the command has it, --fs HZ numbers the rows instead of t_s"
    )]
    MissingColumns { missing: String, found: String },
    #[error("line {line}: {reason}")]
    Malformed { line: u64, reason: String },
    #[error("line {line}: time t_s = {t} is not after the previous sample ({previous})")]
    TimeNotIncreasing { line: u64, t: f64, previous: f64 },
    #[error("sample {index}: time {t} is not after the previous sample's ({previous})")]
    SampleTimeNotIncreasing { index: usize, t: f64, previous: f64 },
    #[error("{0}")]
    Arrays(String),
    #[error("the file has no samples")]
    Empty,
    #[error("cannot read the CSV: {0}")]
    Read(String),
    #[error("{0}")]
    Units(String),
}

/// No body-worn IMU measures beyond these (the widest accelerometers ±400 g, gyroscopes
/// ±4000 °/s, magnetometers ±5000 µT) by a wide margin: a value beyond one is a damaged row or
/// a wrong unit, skipped and counted, never fed to a filter it would wreck.
pub const MAX_ABS_ACC_MPS2: f64 = 1e4;
pub const MAX_ABS_GYR_RADPS: f64 = 500.0;
pub const MAX_ABS_MAG_UT: f64 = 1e5;
/// A time in seconds beyond this is not one (Unix time in seconds reaches it in the year 2286).
pub const MAX_ABS_T_S: f64 = 1e10;

/// A value beyond any sensor's range: where it was (a CSV line, a sample index), its column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutOfRange {
    /// "line" or "sample".
    pub place: &'static str,
    pub at: u64,
    pub column: &'static str,
    pub value: f64,
}

impl std::fmt::Display for OutOfRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} {}: {} = {:e}",
            self.place, self.at, self.column, self.value
        )
    }
}

/// The first value of a sample beyond any sensor's range, by column name.
pub fn out_of_range(
    acc: &[f64; 3],
    gyr: &[f64; 3],
    mag: Option<&[f64; 3]>,
) -> Option<(&'static str, f64)> {
    const ACC: [&str; 3] = ["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"];
    const GYR: [&str; 3] = ["gyr_x_rads", "gyr_y_rads", "gyr_z_rads"];
    const MAG: [&str; 3] = ["mag_x_ut", "mag_y_ut", "mag_z_ut"];
    let beyond = |names: [&'static str; 3], v: &[f64; 3], limit: f64| {
        names
            .into_iter()
            .zip(v)
            .find(|(_, x)| x.abs() > limit)
            .map(|(n, x)| (n, *x))
    };
    beyond(ACC, acc, MAX_ABS_ACC_MPS2)
        .or_else(|| beyond(GYR, gyr, MAX_ABS_GYR_RADPS))
        .or_else(|| mag.and_then(|m| beyond(MAG, m, MAX_ABS_MAG_UT)))
}

/// A time that is not one in seconds.
pub fn time_fault(t: f64) -> Option<String> {
    (t.abs() > MAX_ABS_T_S).then(|| {
        format!("t_s = {t:e} is not a time in seconds (beyond {MAX_ABS_T_S:e} s, the year 2286 in Unix time); are the times in ms, µs or ns?")
    })
}

/// Samples whose median acceleration magnitude decides whether the file is in m/s².
const UNIT_WINDOW: usize = 1000;
/// Full scale of the widest common MEMS gyroscopes (±2000 °/s): no body-worn sensor turns
/// faster, so many samples beyond it mean the column is in °/s, not rad/s.
const GYRO_LIMIT_RADPS: f64 = 2000.0 * std::f64::consts::PI / 180.0;

/// Checks that the columns hold what their names say (m/s², rad/s, µT): a file in g, mg or °/s
/// would otherwise give plausible-looking but wrong gait numbers. Streaming: the accelerometer is
/// judged on the median |a| of the first samples (gravity dominates it in any recording of a
/// worn sensor), the gyroscope as soon as 1 % of the samples lie beyond any gyroscope's range.
#[derive(Debug, Default)]
pub(crate) struct UnitCheck {
    acc_norms: Vec<f64>,
    mag_norms: Vec<f64>,
    /// Intervals between the first samples' times, and whether any rate is taken
    /// (`CsvReader::without_rate_check`).
    intervals: Vec<f64>,
    last_t: Option<f64>,
    any_rate: bool,
    /// The longest interval taken (default [`MAX_DT_S`]).
    slowest_dt_s: Option<f64>,
    decided: bool,
    samples: u64,
    gyro_over_range: u64,
}

impl UnitCheck {
    /// `any_rate`: the times are not checked for a body-worn IMU's rate.
    pub(crate) fn new(any_rate: bool) -> Self {
        UnitCheck {
            any_rate,
            ..UnitCheck::default()
        }
    }

    pub(crate) fn push(&mut self, s: &CsvSample) -> Result<(), CsvError> {
        self.samples += 1;
        if s.gyr_radps.iter().any(|w| w.abs() > GYRO_LIMIT_RADPS) {
            self.gyro_over_range += 1;
            if self.gyro_over_range >= 10 && self.gyro_over_range * 100 >= self.samples {
                return Err(CsvError::Units(format!(
                    "{} of the first {} samples have an angular velocity beyond {:.1} rad/s (2000 °/s, the range of a gyroscope): the gyr_*_rads columns look like °/s; convert them with × π/180",
                    self.gyro_over_range, self.samples, GYRO_LIMIT_RADPS
                )));
            }
        }
        if !self.decided {
            let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            self.acc_norms.push(norm(&s.acc_mps2));
            if let Some(m) = &s.mag_ut {
                self.mag_norms.push(norm(m));
            }
            if let Some(last) = self.last_t.replace(s.t_s) {
                self.intervals.push(s.t_s - last);
            }
            if self.acc_norms.len() >= UNIT_WINDOW {
                return self.decide();
            }
        }
        Ok(())
    }

    /// Decides on what was read (at the end of a file shorter than the window).
    pub(crate) fn decide(&mut self) -> Result<(), CsvError> {
        if self.decided {
            return Ok(());
        }
        self.decided = true;
        let n = self.acc_norms.len();
        let (acc, mag) = (median(&mut self.acc_norms), median(&mut self.mag_norms));
        let interval = median(&mut self.intervals);
        self.acc_norms = Vec::new();
        self.mag_norms = Vec::new();
        self.intervals = Vec::new();
        // Fewer samples than a second or two of any recording: nothing to judge by.
        let Some(acc) = acc.filter(|_| n >= 100) else {
            return Ok(());
        };
        let unit = if (0.5..2.0).contains(&acc) {
            Some("g: multiply by 9.80665")
        } else if (500.0..2000.0).contains(&acc) {
            Some("mg: multiply by 0.00980665")
        } else if !(7.0..13.0).contains(&acc) {
            Some("an unknown unit")
        } else {
            None
        };
        if let Some(unit) = unit {
            return Err(CsvError::Units(format!(
                "the median acceleration magnitude of the first {n} samples is {acc:.3}, not gravity's 9.81 m/s²: the acc_*_mps2 columns look like {unit}"
            )));
        }
        // Body-worn IMUs sample at 5 Hz–5 kHz; a time column in ms, µs or ns steps 10³, 10⁶ or
        // 10⁹ times further.
        let max_dt = self.slowest_dt_s.unwrap_or(MAX_DT_S);
        if let Some(dt) = interval.filter(|dt| !self.any_rate && !(MIN_DT_S..=max_dt).contains(dt))
        {
            let unit = if (MIN_DT_S * 1e3..=MAX_DT_S * 1e3).contains(&dt) {
                "milliseconds: divide by 1000"
            } else if (MIN_DT_S * 1e6..=MAX_DT_S * 1e6).contains(&dt) {
                "microseconds: divide by 10⁶"
            } else if (MIN_DT_S * 1e9..=MAX_DT_S * 1e9).contains(&dt) {
                "nanoseconds: divide by 10⁹"
            } else {
                "an unknown unit"
            };
            // Three significant digits, whatever the magnitude.
            let digits = (2.0 - dt.log10().floor()).clamp(0.0, 12.0) as usize;
            return Err(CsvError::Units(format!(
                "the first {n} samples are a median {dt:.digits$} apart in t_s, a rate of {:.3} Hz, not a body-worn IMU's {:.1} Hz–5 kHz: the t_s column looks like {unit} (or, where the command has it, number the samples with --fs HZ)",
                1.0 / dt,
                1.0 / max_dt
            )));
        }
        // The Earth's field is 22–67 µT everywhere; 0.2–0.7 is the same field in gauss.
        if let Some(m) = mag.filter(|&m| m < 2.0) {
            return Err(CsvError::Units(format!(
                "the median magnetic field of the first {n} samples is {m:.3}, not the Earth's 22–67 µT: the mag_*_ut columns look like gauss; multiply by 100"
            )));
        }
        Ok(())
    }
}

/// The sampling intervals of body-worn IMUs: 5 kHz to 5 Hz.
const MIN_DT_S: f64 = 2e-4;
const MAX_DT_S: f64 = 0.2;

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

const REQUIRED: [&str; 7] = [
    "t_s",
    "acc_x_mps2",
    "acc_y_mps2",
    "acc_z_mps2",
    "gyr_x_rads",
    "gyr_y_rads",
    "gyr_z_rads",
];
const MAG: [&str; 3] = ["mag_x_ut", "mag_y_ut", "mag_z_ut"];
const REF_Q: [&str; 4] = ["ref_q_w", "ref_q_x", "ref_q_y", "ref_q_z"];

/// Where a row's time comes from.
#[derive(Debug, Clone, Copy)]
enum RowTime {
    /// The t_s column (its index).
    Column(usize),
    /// Rows numbered at this rate (row n at n / rate, skipped rows included).
    Numbered(f64),
}

/// Streaming reader: yields samples, skips (and counts) rows with a non-finite IMU value, and
/// fails with the line number on anything malformed.
pub struct CsvReader<R: Read> {
    records: csv::StringRecordsIntoIter<R>,
    time: RowTime,
    /// acc_{x,y,z}, gyr_{x,y,z}.
    imu: [usize; 6],
    mag: Option<[usize; 3]>,
    ref_q: Option<[usize; 4]>,
    movement: Option<usize>,
    previous_t: Option<f64>,
    units: UnitCheck,
    /// Rows skipped because a value was NaN or infinite.
    pub skipped_non_finite: u64,
    /// Rows skipped because a value was beyond any sensor's range, and the first of them.
    pub skipped_out_of_range: u64,
    pub first_out_of_range: Option<OutOfRange>,
    pub rows: u64,
}

impl<R: Read> CsvReader<R> {
    pub fn new(input: R) -> Result<Self, CsvError> {
        Self::open(input, None)
    }

    /// Numbers the rows at `fs` Hz instead of reading their time: row n (from 0, rows skipped
    /// for a non-finite value included, so one bad row shifts no later sample) is at n / fs. The
    /// t_s column is then not needed, and not read when present; its rate is not checked.
    pub fn numbered(input: R, fs: f64) -> Result<Self, CsvError> {
        Self::open(input, Some(fs))
    }

    fn open(input: R, numbered_hz: Option<f64>) -> Result<Self, CsvError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(input);
        let headers = reader
            .headers()
            .map_err(|e| CsvError::Read(e.to_string()))?
            .clone();
        let find = |name: &str| headers.iter().position(|h| h == name);
        let missing: Vec<&str> = REQUIRED
            .iter()
            .copied()
            .filter(|c| find(c).is_none() && !(*c == "t_s" && numbered_hz.is_some()))
            .collect();
        if !missing.is_empty() {
            return Err(CsvError::MissingColumns {
                missing: missing.join(", "),
                found: headers.iter().collect::<Vec<_>>().join(", "),
            });
        }
        let [t_s, imu @ ..] = REQUIRED.map(|c| find(c).unwrap_or_default());
        let time = numbered_hz.map_or(RowTime::Column(t_s), RowTime::Numbered);
        let mag = match MAG.map(find) {
            [Some(x), Some(y), Some(z)] => Some([x, y, z]),
            _ => None,
        };
        let ref_q = match REF_Q.map(find) {
            [Some(w), Some(x), Some(y), Some(z)] => Some([w, x, y, z]),
            _ => None,
        };
        Ok(CsvReader {
            records: reader.into_records(),
            time,
            imu,
            mag,
            ref_q,
            movement: find("movement"),
            previous_t: None,
            units: UnitCheck {
                any_rate: numbered_hz.is_some(),
                ..UnitCheck::default()
            },
            skipped_non_finite: 0,
            skipped_out_of_range: 0,
            first_out_of_range: None,
            rows: 0,
        })
    }

    /// Rates down to 0.5 Hz are taken (`gait noise`: Allan deviations of long, decimated static
    /// logs); times in ms, µs or ns are still found.
    pub fn allowing_slow_rates(mut self) -> Self {
        self.units.slowest_dt_s = Some(2.0);
        self
    }

    pub fn has_magnetometer(&self) -> bool {
        self.mag.is_some()
    }

    fn parse(
        &mut self,
        record: &csv::StringRecord,
        line: u64,
    ) -> Result<Option<CsvSample>, CsvError> {
        let field = |i: usize| -> Result<f64, CsvError> {
            let text = record.get(i).ok_or_else(|| CsvError::Malformed {
                line,
                reason: format!("{} fields, expected at least {}", record.len(), i + 1),
            })?;
            text.parse::<f64>().map_err(|_| CsvError::Malformed {
                line,
                reason: format!("`{text}` is not a number"),
            })
        };
        let t = match self.time {
            RowTime::Numbered(fs) => self.rows.saturating_sub(1) as f64 / fs,
            RowTime::Column(i) => field(i)?,
        };
        let v: Vec<f64> = std::iter::once(Ok(t))
            .chain(self.imu.iter().map(|&i| field(i)))
            .collect::<Result<_, _>>()?;
        let mag = match self.mag {
            Some(idx) => {
                let m = [field(idx[0])?, field(idx[1])?, field(idx[2])?];
                m.iter().all(|x| x.is_finite()).then_some(m)
            }
            None => None,
        };
        let ref_q = match self.ref_q {
            Some(idx) => {
                let q = [
                    field(idx[0])?,
                    field(idx[1])?,
                    field(idx[2])?,
                    field(idx[3])?,
                ];
                q.iter().all(|x| x.is_finite()).then_some(q)
            }
            None => None,
        };
        let movement = match self.movement {
            Some(i) => Some(field(i)? != 0.0),
            None => None,
        };
        if !v.iter().all(|x| x.is_finite()) {
            self.skipped_non_finite += 1;
            return Ok(None);
        }
        let t = v[0];
        if let Some(reason) = time_fault(t) {
            return Err(CsvError::Malformed { line, reason });
        }
        let (acc, gyr) = ([v[1], v[2], v[3]], [v[4], v[5], v[6]]);
        if let Some((column, value)) = out_of_range(&acc, &gyr, mag.as_ref()) {
            self.skipped_out_of_range += 1;
            self.first_out_of_range.get_or_insert(OutOfRange {
                place: "line",
                at: line,
                column,
                value,
            });
            return Ok(None);
        }
        if let Some(previous) = self.previous_t
            && t <= previous
        {
            return Err(CsvError::TimeNotIncreasing { line, t, previous });
        }
        self.previous_t = Some(t);
        Ok(Some(CsvSample {
            t_s: t,
            acc_mps2: acc,
            gyr_radps: gyr,
            mag_ut: mag,
            ref_q,
            movement,
        }))
    }
}

impl<R: Read> Iterator for CsvReader<R> {
    type Item = Result<CsvSample, CsvError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let Some(record) = self.records.next() else {
                // A file shorter than the unit window is judged on all its samples.
                return self.units.decide().err().map(Err);
            };
            let record = match record {
                Ok(r) => r,
                Err(e) => {
                    let line = e.position().map_or(0, |p| p.line());
                    return Some(Err(CsvError::Malformed {
                        line,
                        reason: e.to_string(),
                    }));
                }
            };
            self.rows += 1;
            let line = record.position().map_or(self.rows + 1, |p| p.line());
            match self.parse(&record, line) {
                Ok(Some(sample)) => {
                    return Some(self.units.push(&sample).map(|()| sample));
                }
                Ok(None) => continue,
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n";

    fn read(text: &str) -> Result<Vec<CsvSample>, CsvError> {
        CsvReader::new(text.as_bytes())?.collect()
    }

    #[test]
    fn reads_rows() {
        let s = read(&format!("{HEAD}0,9.8,0,0,0.1,0,0\n0.01,9.7,0,0,0.2,0,0\n")).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[1].acc_mps2[0], 9.7);
        assert_eq!(s[1].gyr_radps[0], 0.2);
        assert_eq!(s[0].mag_ut, None);
    }

    #[test]
    fn nan_rows_are_counted_and_skipped() {
        let text = format!("{HEAD}0,9.8,0,0,0,0,0\n0.01,NaN,0,0,0,0,0\n0.02,9.8,0,0,0,0,0\n");
        let mut r = CsvReader::new(text.as_bytes()).unwrap();
        let n = r.by_ref().filter(|s| s.is_ok()).count();
        assert_eq!(n, 2);
        assert_eq!(r.skipped_non_finite, 1);
    }

    #[test]
    fn values_beyond_any_sensor_are_counted_with_line_and_column() {
        let text = format!(
            "{HEAD}0,9.8,0,0,0,0,0\n0.01,9.8,1e308,0,0,0,0\n0.02,9.8,0,0,0,0,-600\n0.03,9.8,0,0,0,0,0\n"
        );
        let mut r = CsvReader::new(text.as_bytes()).unwrap();
        let n = r.by_ref().filter(|s| s.is_ok()).count();
        assert_eq!(n, 2);
        assert_eq!(r.skipped_out_of_range, 2);
        let first = r.first_out_of_range.unwrap();
        assert_eq!(first.to_string(), "line 3: acc_y_mps2 = 1e308");
    }

    #[test]
    fn a_time_that_is_no_time_in_seconds_is_an_error_with_its_line() {
        let err = read(&format!("{HEAD}0,9.8,0,0,0,0,0\n1e308,9.8,0,0,0,0,0\n")).unwrap_err();
        let text = err.to_string();
        assert!(
            text.starts_with("line 3: t_s = 1e308 is not a time in seconds"),
            "{text}"
        );
    }

    #[test]
    fn slow_rates_still_refuse_milliseconds() {
        let rows: String = (0..200)
            .map(|i| format!("{},9.8,0,0,0,0,0\n", i * 10))
            .collect();
        let text = format!("{HEAD}{rows}");
        let reader = CsvReader::new(text.as_bytes())
            .unwrap()
            .allowing_slow_rates();
        let err = reader.collect::<Result<Vec<_>, _>>().unwrap_err();
        assert!(err.to_string().contains("milliseconds"), "{err}");
        // One sample a second (a decimated static log) is taken.
        let rows: String = (0..200).map(|i| format!("{i},9.8,0,0,0,0,0\n")).collect();
        let text = format!("{HEAD}{rows}");
        let reader = CsvReader::new(text.as_bytes())
            .unwrap()
            .allowing_slow_rates();
        assert_eq!(reader.collect::<Result<Vec<_>, _>>().unwrap().len(), 200);
    }

    #[test]
    fn malformed_row_names_its_line() {
        let err = read(&format!("{HEAD}0,9.8,0,0,0,0,0\n0.01,9.8,abc,0,0,0,0\n")).unwrap_err();
        assert_eq!(err.to_string(), "line 3: `abc` is not a number");
        let err = read(&format!("{HEAD}0,9.8,0,0\n")).unwrap_err();
        assert!(err.to_string().starts_with("line 2:"), "{err}");
    }

    #[test]
    fn missing_columns_are_listed() {
        let err = read("t_s,acc_x_mps2\n0,1\n").unwrap_err();
        assert!(
            err.to_string()
                .contains("acc_y_mps2, acc_z_mps2, gyr_x_rads"),
            "{err}"
        );
    }

    #[test]
    fn time_must_increase() {
        let err = read(&format!("{HEAD}0,9.8,0,0,0,0,0\n0,9.8,0,0,0,0,0\n")).unwrap_err();
        assert!(
            matches!(err, CsvError::TimeNotIncreasing { line: 3, .. }),
            "{err}"
        );
    }

    /// `n` rows of a walk-like signal: gravity on x plus a 2 Hz sway, 1 rad/s of yaw, scaled.
    fn walk(n: usize, acc_scale: f64, gyr_scale: f64, mag: Option<f64>) -> String {
        let mut text = HEAD.trim_end().to_owned();
        if mag.is_some() {
            text += ",mag_x_ut,mag_y_ut,mag_z_ut";
        }
        text += "\n";
        for i in 0..n {
            let t = i as f64 / 100.0;
            let w = (2.0 * std::f64::consts::TAU * t).sin();
            let acc = [9.81 + 2.0 * w, 0.5 * w, 1.0];
            let gyr = [1.0 * w, 0.3, -0.2];
            text += &format!("{t}");
            for a in acc {
                text += &format!(",{}", a * acc_scale);
            }
            for g in gyr {
                text += &format!(",{}", g * gyr_scale);
            }
            if let Some(m) = mag {
                text += &format!(",{},0,{}", 20.0 * m, 40.0 * m);
            }
            text += "\n";
        }
        text
    }

    #[test]
    fn si_units_pass_the_unit_check() {
        assert_eq!(read(&walk(3000, 1.0, 1.0, Some(1.0))).unwrap().len(), 3000);
        // Shorter than the window: judged at the end, still fine.
        assert_eq!(read(&walk(300, 1.0, 1.0, None)).unwrap().len(), 300);
    }

    #[test]
    fn acceleration_in_g_or_mg_is_an_error() {
        let g = 1.0 / 9.80665;
        let err = read(&walk(3000, g, 1.0, None)).unwrap_err();
        assert!(
            err.to_string().contains("look like g: multiply by 9.80665"),
            "{err}"
        );
        let err = read(&walk(3000, 1000.0 * g, 1.0, None)).unwrap_err();
        assert!(err.to_string().contains("look like mg"), "{err}");
        // A short file is judged at its end.
        let err = read(&walk(200, g, 1.0, None)).unwrap_err();
        assert!(err.to_string().contains("first 200 samples"), "{err}");
    }

    /// The walk with its time column multiplied by `scale`.
    fn walk_timed(scale: f64) -> String {
        let text = walk(3000, 1.0, 1.0, None);
        let mut lines = text.lines();
        let mut out = format!("{}\n", lines.next().unwrap_or_default());
        for line in lines {
            let (t, rest) = line.split_once(',').unwrap_or_default();
            out += &format!("{},{rest}\n", t.parse::<f64>().unwrap_or_default() * scale);
        }
        out
    }

    #[test]
    fn time_in_milliseconds_or_nanoseconds_is_an_error() {
        assert_eq!(read(&walk_timed(1.0)).map(|s| s.len()).ok(), Some(3000));
        let err = read(&walk_timed(1e3)).unwrap_err();
        assert!(err.to_string().contains("looks like milliseconds"), "{err}");
        let err = read(&walk_timed(1e9)).unwrap_err();
        assert!(err.to_string().contains("looks like nanoseconds"), "{err}");
        // Unless the caller numbers the samples at a rate of its own (--fs).
        let text = walk_timed(1e3);
        let reader = CsvReader::numbered(text.as_bytes(), 100.0).unwrap();
        assert_eq!(reader.filter(|s| s.is_ok()).count(), 3000);
    }

    /// `--fs`: row n is at n / fs, skipped rows counted, so a bad row shifts no later sample; no
    /// t_s column is needed then (without `--fs` its absence is an error that names `--fs`).
    #[test]
    fn numbered_rows_keep_their_times_across_a_skipped_row() {
        let text = "acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n\
                    0,0,9.81,0,0,0\n0,0,9.81,0,0,0\n0,0,NaN,0,0,0\n0,0,9.81,0,0,0\n";
        let reader = CsvReader::numbered(text.as_bytes(), 50.0).unwrap();
        let times: Vec<f64> = reader.map(|s| s.unwrap().t_s).collect();
        assert_eq!(times, [0.0, 0.02, 0.06]);
        let err = CsvReader::new(text.as_bytes()).err().unwrap().to_string();
        assert!(err.contains("t_s") && err.contains("--fs"), "{err}");
        // A t_s column present is not read: the rows are numbered.
        let with_time = "t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_rads,gyr_y_rads,gyr_z_rads\n\
                         5,0,0,9.81,0,0,0\n7,0,0,9.81,0,0,0\n";
        let times: Vec<f64> = CsvReader::numbered(with_time.as_bytes(), 10.0)
            .unwrap()
            .map(|s| s.unwrap().t_s)
            .collect();
        assert_eq!(times, [0.0, 0.1]);
    }

    #[test]
    fn angular_velocity_in_degrees_per_second_is_an_error() {
        let err = read(&walk(3000, 1.0, 180.0 / std::f64::consts::PI, None)).unwrap_err();
        assert!(err.to_string().contains("look like °/s"), "{err}");
        // A few corrupt spikes in a rad/s file are not a unit error.
        let mut text = walk(3000, 1.0, 1.0, None);
        text += "30.00,9.81,0,0,500,0,0\n30.01,9.81,0,0,500,0,0\n";
        assert_eq!(read(&text).unwrap().len(), 3002);
    }

    #[test]
    fn magnetic_field_in_gauss_is_an_error() {
        let err = read(&walk(3000, 1.0, 1.0, Some(0.01))).unwrap_err();
        assert!(err.to_string().contains("look like gauss"), "{err}");
    }
}
