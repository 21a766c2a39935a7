//! Reader of the shared IMU CSV format: one header line, one row per sample, columns
//! `t_s, acc_{x,y,z}_mps2, gyr_{x,y,z}_rads` and optionally `mag_{x,y,z}_ut`; other columns
//! `ref_q_{w,x,y,z}` (reference orientation, sensor -> earth) and `movement` are read when present;
//! other columns are ignored.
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
        "missing column(s) {missing}; an IMU CSV needs t_s, acc_x_mps2, acc_y_mps2, acc_z_mps2, gyr_x_rads, gyr_y_rads, gyr_z_rads (found: {found})"
    )]
    MissingColumns { missing: String, found: String },
    #[error("line {line}: {reason}")]
    Malformed { line: u64, reason: String },
    #[error("line {line}: time t_s = {t} is not after the previous sample ({previous})")]
    TimeNotIncreasing { line: u64, t: f64, previous: f64 },
    #[error("the file has no samples")]
    Empty,
    #[error("cannot read the CSV: {0}")]
    Read(String),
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

/// Streaming reader: yields samples, skips (and counts) rows with a non-finite IMU value, and
/// fails with the line number on anything malformed.
pub struct CsvReader<R: Read> {
    records: csv::StringRecordsIntoIter<R>,
    required: [usize; 7],
    mag: Option<[usize; 3]>,
    ref_q: Option<[usize; 4]>,
    movement: Option<usize>,
    previous_t: Option<f64>,
    /// Rows skipped because a value was NaN or infinite.
    pub skipped_non_finite: u64,
    pub rows: u64,
}

impl<R: Read> CsvReader<R> {
    pub fn new(input: R) -> Result<Self, CsvError> {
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
            .filter(|c| find(c).is_none())
            .collect();
        if !missing.is_empty() {
            return Err(CsvError::MissingColumns {
                missing: missing.join(", "),
                found: headers.iter().collect::<Vec<_>>().join(", "),
            });
        }
        let required = REQUIRED.map(|c| find(c).unwrap_or_default());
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
            required,
            mag,
            ref_q,
            movement: find("movement"),
            previous_t: None,
            skipped_non_finite: 0,
            rows: 0,
        })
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
        let v: Vec<f64> = self
            .required
            .iter()
            .map(|&i| field(i))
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
        if let Some(previous) = self.previous_t
            && t <= previous
        {
            return Err(CsvError::TimeNotIncreasing { line, t, previous });
        }
        self.previous_t = Some(t);
        Ok(Some(CsvSample {
            t_s: t,
            acc_mps2: [v[1], v[2], v[3]],
            gyr_radps: [v[4], v[5], v[6]],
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
            let record = match self.records.next()? {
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
                Ok(Some(sample)) => return Some(Ok(sample)),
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
}
