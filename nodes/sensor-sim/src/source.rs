//! Signals of the simulated sensor unit, in sensor axes and SI units, with known truth.
use std::f64::consts::PI;
use std::path::Path;

use anyhow::Context;
use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::StdRng;

const G: f64 = 9.80665;

/// What the sensor measures at sample k (time t_s since power-on).
pub trait Source: Send {
    fn sample(&mut self, k: u64, t_s: f64) -> ([f64; 3], [f64; 3]);
    fn describe(&self) -> serde_json::Value;
}

/// A unit lying still, z up: gravity plus white noise and a constant gyroscope bias.
pub struct Still {
    pub gyr_bias_radps: [f64; 3],
    pub acc_noise_mps2: f64,
    pub gyr_noise_radps: f64,
    rng: StdRng,
}

impl Still {
    pub fn new(seed: u64) -> Self {
        Still {
            gyr_bias_radps: [0.0; 3],
            acc_noise_mps2: 0.01,
            gyr_noise_radps: 0.002,
            rng: StdRng::seed_from_u64(seed),
        }
    }
}

fn noise(rng: &mut StdRng, sd: f64) -> f64 {
    // Sum of 4 uniforms: close enough to Gaussian for sensor noise, and cheap.
    let u: f64 = (0..4).map(|_| rng.random::<f64>() - 0.5).sum();
    u * sd * (3.0f64).sqrt()
}

impl Source for Still {
    fn sample(&mut self, _k: u64, _t: f64) -> ([f64; 3], [f64; 3]) {
        let (a, w) = (self.acc_noise_mps2, self.gyr_noise_radps);
        let r = &mut self.rng;
        (
            [noise(r, a), noise(r, a), G + noise(r, a)],
            [
                self.gyr_bias_radps[0] + noise(r, w),
                self.gyr_bias_radps[1] + noise(r, w),
                self.gyr_bias_radps[2] + noise(r, w),
            ],
        )
    }
    fn describe(&self) -> serde_json::Value {
        serde_json::json!({ "kind": "still", "gyr_bias_radps": self.gyr_bias_radps,
            "acc_noise_mps2": self.acc_noise_mps2, "gyr_noise_radps": self.gyr_noise_radps })
    }
}

/// Straight walking after a standing start, sensor mounted in body axes (x forward, y left,
/// z up). The pelvis rises and falls once per step (lowest at each initial contact), sways
/// towards the stance leg once per stride, and rotates about the vertical with the stride.
/// The truth (initial contacts with side, step time, step length) is in `describe()`.
pub struct Walk {
    pub standing_s: f64,
    pub step_time_s: f64,
    pub step_length_m: f64,
    /// Peak-to-peak vertical excursion of the pelvis per step.
    pub vertical_excursion_m: f64,
    pub lateral_sway_m: f64,
    pub yaw_amplitude_rad: f64,
    pub steps: u32,
    rng: StdRng,
}

impl Walk {
    pub fn new(seed: u64) -> Self {
        Walk {
            standing_s: 3.0,
            step_time_s: 0.55,
            step_length_m: 0.65,
            vertical_excursion_m: 0.04,
            lateral_sway_m: 0.02,
            yaw_amplitude_rad: 0.08,
            steps: 40,
            rng: StdRng::seed_from_u64(seed),
        }
    }

    fn walking(&self, t: f64) -> Option<f64> {
        let tw = t - self.standing_s;
        (tw >= 0.0 && tw < self.steps as f64 * self.step_time_s).then_some(tw)
    }
}

impl Source for Walk {
    fn sample(&mut self, _k: u64, t: f64) -> ([f64; 3], [f64; 3]) {
        let mut acc = [0.0, 0.0, G];
        let mut gyr = [0.0; 3];
        if let Some(tw) = self.walking(t) {
            let ws = 2.0 * PI / self.step_time_s; // step frequency
            let wr = ws / 2.0; // stride frequency
            // z = -(h/2) cos(ws t): lowest at each initial contact (t = k * step time).
            acc[2] += self.vertical_excursion_m / 2.0 * ws * ws * (ws * tw).cos();
            // Forward speed dips at initial contact: x'' = A sin(ws t).
            acc[0] += 0.8 * (ws * tw).sin();
            // Lateral: y = s sin(wr t) (towards the left foot first).
            acc[1] += -self.lateral_sway_m * wr * wr * (wr * tw).sin();
            // Pelvic rotation about z: psi = a sin(wr t) -> rate a wr cos(wr t).
            gyr[2] += self.yaw_amplitude_rad * wr * (wr * tw).cos();
            gyr[0] += 0.05 * wr * (wr * tw).cos();
        }
        let r = &mut self.rng;
        for v in acc.iter_mut() {
            *v += noise(r, 0.02);
        }
        for v in gyr.iter_mut() {
            *v += noise(r, 0.003);
        }
        (acc, gyr)
    }

    fn describe(&self) -> serde_json::Value {
        let contacts: Vec<serde_json::Value> = (0..=self.steps)
            .map(|i| {
                serde_json::json!({ "t_s": self.standing_s + i as f64 * self.step_time_s,
                    "side": if i % 2 == 0 { "left" } else { "right" } })
            })
            .collect();
        serde_json::json!({
            "kind": "walk", "standing_s": self.standing_s, "step_time_s": self.step_time_s,
            "step_length_m": self.step_length_m, "speed_mps": self.step_length_m / self.step_time_s,
            "cadence_spm": 60.0 / self.step_time_s, "vertical_excursion_m": self.vertical_excursion_m,
            "steps": self.steps, "initial_contacts": contacts,
            "note": "kinematic model; times in seconds since the device powered on (counter 0)",
        })
    }
}

/// An IMU CSV (shared data format) resampled to the sensor's rate by linear interpolation,
/// looped; its axes are taken as the simulated sensor's axes.
pub struct CsvSource {
    t: Vec<f64>,
    acc: Vec<[f64; 3]>,
    gyr: Vec<[f64; 3]>,
    name: String,
    cursor: usize,
}

impl CsvSource {
    pub fn open(path: &Path) -> anyhow::Result<Self> {
        let file =
            std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
        let mut src = CsvSource {
            t: vec![],
            acc: vec![],
            gyr: vec![],
            name: String::new(),
            cursor: 0,
        };
        for s in gait_io::CsvReader::new(std::io::BufReader::new(file))? {
            let s = s.with_context(|| path.display().to_string())?;
            src.t.push(s.t_s);
            src.acc.push(s.acc_mps2);
            src.gyr.push(s.gyr_radps);
        }
        anyhow::ensure!(
            src.t.len() >= 2,
            "{}: fewer than two samples",
            path.display()
        );
        src.name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(src)
    }

    fn at(&mut self, t: f64) -> ([f64; 3], [f64; 3]) {
        let first = self.t[0];
        let span = self.t[self.t.len() - 1] - first;
        let tt = first + t.rem_euclid(span);
        if self.cursor >= self.t.len() - 1 || self.t[self.cursor] > tt {
            self.cursor = 0;
        }
        while self.cursor < self.t.len() - 2 && self.t[self.cursor + 1] <= tt {
            self.cursor += 1;
        }
        let (i, j) = (self.cursor, self.cursor + 1);
        let f = ((tt - self.t[i]) / (self.t[j] - self.t[i])).clamp(0.0, 1.0);
        let lerp = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|c| a[c] + f * (b[c] - a[c]));
        (
            lerp(self.acc[i], self.acc[j]),
            lerp(self.gyr[i], self.gyr[j]),
        )
    }
}

impl Source for CsvSource {
    fn sample(&mut self, _k: u64, t: f64) -> ([f64; 3], [f64; 3]) {
        self.at(t)
    }
    fn describe(&self) -> serde_json::Value {
        serde_json::json!({ "kind": "csv", "file": self.name, "samples": self.t.len(),
            "duration_s": self.t[self.t.len() - 1] - self.t[0] })
    }
}

/// A move-and-hold calibration session (24 holds of 2.5 s, 1.5 s turns between them) of a unit
/// with known misalignment, scale and bias errors, for checking `gait calibrate` end to end.
/// The true errors are in `describe()`; after the last hold the unit stays still.
pub struct Calibration {
    session: gait_calibration::session::Session,
    errors: gait_calibration::session::SensorErrors,
}

impl Calibration {
    pub fn new(fs: f64, seed: u64) -> Self {
        use gait_calibration::fong::Triad;
        // About 2° misalignment, 3–4 % scale, 0.05 g and 2 °/s bias: a typical uncalibrated MEMS unit.
        let errors = gait_calibration::session::SensorErrors {
            acc: Triad {
                matrix: [[1.03, -0.035, 0.02], [0.0, 0.97, -0.03], [0.0, 0.0, 1.04]],
                bias: [0.45, -0.3, 0.5],
            },
            gyr: Triad {
                matrix: [
                    [0.97, -0.02, 0.03],
                    [0.015, 1.03, -0.035],
                    [-0.02, 0.025, 1.02],
                ],
                bias: [0.035, -0.02, 0.03],
            },
            acc_noise_mps2: 0.02,
            gyr_noise_radps: 0.004,
        };
        let session = gait_calibration::session::generate(&errors, 24, 2.5, 1.5, fs, seed);
        Calibration { session, errors }
    }
}

impl Source for Calibration {
    fn sample(&mut self, k: u64, _t: f64) -> ([f64; 3], [f64; 3]) {
        let i = (k as usize).min(self.session.acc.len() - 1);
        (self.session.acc[i], self.session.gyr[i])
    }
    fn describe(&self) -> serde_json::Value {
        serde_json::json!({
            "kind": "calibration",
            "model": "raw = inverse(matrix) * true + bias (the inverse of `gait calibrate`'s model)",
            "accelerometer": { "matrix": self.errors.acc.matrix, "bias": self.errors.acc.bias },
            "gyroscope": { "matrix": self.errors.gyr.matrix, "bias": self.errors.gyr.bias },
            "holds": self.session.holds.len(),
            "note": "sample k of the session is sample k since power-on; the session starts at counter 0",
        })
    }
}
