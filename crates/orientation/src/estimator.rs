//! The orientation core that the node, `gait orientation` and the tests all run: one of the
//! published filters plus, when enabled, initialisation from the first samples, rest detection
//! with gyroscope-bias estimation and rejection of accelerometer samples that disagree with the
//! estimate (heel strikes). Sans-IO: samples in, estimates out; time only from the samples.
use crate::filters::{BasicVqf, Madgwick, Mahony};
use crate::rest::{RestBiasEstimator, RestParams};
pub use gait_model::ImuSample;
use gait_model::quat::{self, IDENTITY, Quat, Vec3};

pub const STANDARD_GRAVITY: f64 = 9.80665;

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// Madgwick 2010 gradient descent (IMU, or MARG with --mag)
    Madgwick,
    /// Mahony 2008 explicit complementary filter with integral bias term
    Mahony,
    /// BasicVQF (Laidig & Seel 2023): accelerometer low-passed in the inertial frame
    BasicVqf,
}

impl Algorithm {
    pub const ALL: [Algorithm; 3] = [Algorithm::Madgwick, Algorithm::Mahony, Algorithm::BasicVqf];
    /// The names the command line takes, in the order of [`Algorithm::ALL`].
    pub const NAMES: [&'static str; 3] = ["madgwick", "mahony", "basic-vqf"];

    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Madgwick => "madgwick",
            Algorithm::Mahony => "mahony",
            Algorithm::BasicVqf => "basic-vqf",
        }
    }
}

impl std::str::FromStr for Algorithm {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Algorithm::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| format!("unknown filter `{s}` (madgwick, mahony or basic-vqf)"))
    }
}

/// Ignore accelerometer samples that cannot be gravity: their norm differs from g by more than
/// `norm_threshold_mps2` (a heel strike), or their direction differs from the estimated gravity by
/// more than `threshold_deg` (Fusion's acceleration rejection). After `timeout_s` of mostly
/// rejected samples the filter trusts the accelerometer again until it agrees.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct AccRejection {
    pub threshold_deg: f64,
    pub norm_threshold_mps2: f64,
    pub timeout_s: f64,
}

impl Default for AccRejection {
    fn default() -> Self {
        AccRejection {
            threshold_deg: f64::INFINITY,
            norm_threshold_mps2: 0.2 * STANDARD_GRAVITY,
            timeout_s: 5.0,
        }
    }
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct EstimatorConfig {
    pub algorithm: Algorithm,
    /// Use the magnetometer (9D) when the samples carry one.
    pub use_mag: bool,
    pub beta: f64,
    pub k_p: f64,
    pub k_i: f64,
    pub tau_acc_s: f64,
    pub tau_mag_s: f64,
    /// Nominal sampling rate; None = from the first samples' time stamps.
    pub rate_hz: Option<f64>,
    /// Samples held at the start to initialise (rate, orientation, still-start bias).
    pub init_samples: usize,
    /// Start from the orientation of the first samples' gravity (and field) instead of identity.
    pub init_from_gravity: bool,
    pub rest: Option<RestParams>,
    pub acc_rejection: Option<AccRejection>,
}

/// Madgwick's default gain in his reference code; BROAD's best single β for 9D was 0.12.
/// Mahony's defaults are those of his reference code (twoKp = 2·0.5, twoKi = 0 on half the
/// cross product, i.e. k_P = 0.5, k_I = 0 here); the ahrs package's k_P = 1, k_I = 0.3 diverged
/// on BROAD's fast trials.
pub const DEFAULT_BETA: f64 = 0.1;

impl EstimatorConfig {
    /// The filter exactly as published: identity start, no rest bias, no rejection.
    pub fn published(algorithm: Algorithm) -> Self {
        EstimatorConfig {
            algorithm,
            use_mag: false,
            beta: DEFAULT_BETA,
            k_p: 0.5,
            k_i: 0.0,
            tau_acc_s: 3.0,
            tau_mag_s: 9.0,
            rate_hz: None,
            init_samples: 2,
            init_from_gravity: false,
            rest: None,
            acc_rejection: None,
        }
    }

    /// With the improvements: start from gravity (and a still start's bias), rest-bias
    /// estimation. Acceleration rejection is left off: on BROAD it made every filter worse
    /// (it starves the inclination correction during sustained translation; see the README).
    pub fn improved(algorithm: Algorithm) -> Self {
        EstimatorConfig {
            init_samples: 25,
            init_from_gravity: true,
            rest: Some(RestParams::default()),
            acc_rejection: None,
            ..EstimatorConfig::published(algorithm)
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum State {
    Initializing,
    Converged,
    AtRest,
    /// Accelerometer rejected for longer than the timeout: inclination from the gyroscope only.
    Degraded,
}

#[derive(Debug, Clone, Copy)]
pub struct Estimate {
    pub t_s: f64,
    /// Sensor (or body) -> earth, earth z up; with the magnetometer y = magnetic north (ENU).
    pub q: Quat,
    pub gyr_bias: Vec3,
    /// Angular velocity minus the bias estimate, sensor (body) frame, rad/s.
    pub gyr: Vec3,
    /// Acceleration in the earth frame without gravity, m/s².
    pub earth_acc: Vec3,
    pub state: State,
    pub acc_rejected: bool,
}

#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct EstimatorCounters {
    pub samples: u64,
    pub skipped_non_finite: u64,
    /// Steps whose time stamp did not advance or jumped: integrated over the nominal period.
    pub time_gaps: u64,
    /// Samples missing in short gaps, bridged by interpolating the angular velocity.
    pub bridged_samples: u64,
    pub acc_rejected: u64,
    pub rest_samples: u64,
    /// Times the filter's state stopped being finite (values no sensor gives) and it started
    /// again from the next samples, the diverged sample's estimate dropped.
    pub filter_restarts: u64,
}

// One filter per estimator, never moved in a hot loop: size difference is harmless.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum Filter {
    Madgwick(Madgwick),
    Mahony(Mahony),
    BasicVqf(BasicVqf),
}

struct Running {
    filter: Filter,
    rest: Option<RestBiasEstimator>,
    ts: f64,
    last_t: f64,
    gravity: f64,
    started_t: f64,
    rejection_s: f64,
    recovering: bool,
    /// The previous sample's bias-corrected angular velocity (to bridge lost samples).
    last_gyr: Option<Vec3>,
}

pub struct OrientationEstimator {
    config: EstimatorConfig,
    held: Vec<ImuSample>,
    running: Option<Running>,
    pub counters: EstimatorCounters,
}

/// Madgwick's MARG earth frame has magnetic north on x; we publish ENU (north on y).
const NWU_TO_ENU: f64 = std::f64::consts::FRAC_PI_2;

impl OrientationEstimator {
    pub fn new(config: EstimatorConfig) -> Self {
        OrientationEstimator {
            config,
            held: Vec::new(),
            running: None,
            counters: EstimatorCounters::default(),
        }
    }

    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Feeds one sample; returns the estimates that became available (none while the first
    /// `init_samples` are held, then those samples' estimates at once).
    pub fn push(&mut self, sample: ImuSample) -> Vec<Estimate> {
        let mut out = Vec::new();
        self.push_into(sample, &mut out);
        out
    }

    /// [`push`](Self::push) appending to `out`: no allocation per sample on hot paths.
    pub fn push_into(&mut self, sample: ImuSample, out: &mut Vec<Estimate>) {
        let finite = sample.t_s.is_finite()
            && sample
                .acc
                .iter()
                .chain(sample.gyr.iter())
                .all(|v| v.is_finite());
        if !finite {
            self.counters.skipped_non_finite += 1;
            return;
        }
        let sample = ImuSample {
            mag: sample.mag.filter(|m| m.iter().all(|v| v.is_finite())),
            ..sample
        };
        self.counters.samples += 1;
        if self.running.is_some() {
            out.extend(self.step(&sample));
            return;
        }
        self.held.push(sample);
        if self.held.len() < self.config.init_samples.max(2) {
            return;
        }
        self.start();
        let held = std::mem::take(&mut self.held);
        out.extend(held.iter().filter_map(|s| self.step(s)));
    }

    /// Ends the input: estimates for samples still held (a record shorter than the init window).
    pub fn finish(&mut self) -> Vec<Estimate> {
        if self.running.is_some() || self.held.len() < 2 {
            return Vec::new();
        }
        self.start();
        let held = std::mem::take(&mut self.held);
        held.iter().filter_map(|s| self.step(s)).collect()
    }

    fn start(&mut self) {
        let c = &self.config;
        let held = &self.held;
        let n = held.len() as f64;
        let ts = match c.rate_hz {
            Some(fs) => 1.0 / fs,
            None => {
                let mut dts: Vec<f64> = held.windows(2).map(|w| w[1].t_s - w[0].t_s).collect();
                dts.sort_by(f64::total_cmp);
                dts.get(dts.len() / 2)
                    .copied()
                    .filter(|d| *d > 0.0)
                    .unwrap_or(0.01)
            }
        };
        let mean = |f: &dyn Fn(&ImuSample) -> Vec3| held.iter().map(f).sum::<Vec3>() / n;
        let acc = mean(&|s| s.acc);
        let gyr = mean(&|s| s.gyr);
        let mags: Vec<Vec3> = held.iter().filter_map(|s| s.mag).collect();
        let mag = (c.use_mag && mags.len() == held.len()).then(|| mags.iter().sum::<Vec3>() / n);
        let still = held
            .iter()
            .all(|s| (s.gyr - gyr).norm() < 2f64.to_radians() && (s.acc - acc).norm() < 0.5);
        let q0 = if c.init_from_gravity {
            quat::from_gravity(&acc, mag.as_ref()).unwrap_or(IDENTITY)
        } else {
            IDENTITY
        };
        let filter = match c.algorithm {
            Algorithm::Madgwick => {
                let mut f = Madgwick::new(c.beta);
                f.q = if c.init_from_gravity && mag.is_some() {
                    quat::about_vertical(-NWU_TO_ENU, &q0)
                } else {
                    q0
                };
                Filter::Madgwick(f)
            }
            Algorithm::Mahony => {
                let mut f = Mahony::new(c.k_p, c.k_i);
                f.q = q0;
                Filter::Mahony(f)
            }
            Algorithm::BasicVqf => {
                let mut f = BasicVqf::new(c.tau_acc_s, c.tau_mag_s, ts);
                if c.init_from_gravity {
                    f.gyr_quat = quat::from_gravity(&acc, None).unwrap_or(IDENTITY);
                }
                Filter::BasicVqf(f)
            }
        };
        let rest = c.rest.map(|p| {
            let mut r = RestBiasEstimator::new(p, ts);
            if still && gyr.amax() <= p.bias_limit_dps.to_radians() {
                r.set_bias(gyr);
            }
            r
        });
        let gravity = if still && c.init_from_gravity {
            acc.norm()
        } else {
            STANDARD_GRAVITY
        };
        self.running = Some(Running {
            filter,
            rest,
            ts,
            last_t: f64::NAN,
            gravity,
            started_t: held[0].t_s,
            rejection_s: 0.0,
            recovering: false,
            last_gyr: None,
        });
    }

    fn step(&mut self, s: &ImuSample) -> Option<Estimate> {
        let use_mag = self.config.use_mag;
        let rejection = self.config.acc_rejection;
        let r = self.running.as_mut()?;
        let raw_dt = s.t_s - r.last_t;
        let mut dt = if r.last_t.is_nan() {
            r.ts
        } else if raw_dt > 0.0 && raw_dt < 0.5_f64.max(10.0 * r.ts) {
            raw_dt
        } else {
            self.counters.time_gaps += 1;
            r.ts
        };
        r.last_t = s.t_s;
        let bias = match &mut r.rest {
            Some(rest) => {
                let b = rest.push(&s.gyr, &s.acc);
                if rest.at_rest {
                    self.counters.rest_samples += 1;
                }
                b
            }
            None => Vec3::zeros(),
        };
        let gyr = s.gyr - bias;
        let mag = if use_mag { s.mag } else { None };
        let before = current(&r.filter, use_mag);
        let mut rejected = false;
        if let Some(rej) = rejection {
            let predicted = quat::rotate_inverse(&before, &Vec3::z());
            let angle = s
                .acc
                .try_normalize(1e-9)
                .map_or(0.0, |a| a.dot(&predicted).clamp(-1.0, 1.0).acos());
            let agrees = angle <= rej.threshold_deg.to_radians()
                && (s.acc.norm() - r.gravity).abs() <= rej.norm_threshold_mps2;
            if agrees {
                r.rejection_s = (r.rejection_s - dt / 9.0).max(0.0);
                if r.recovering {
                    r.recovering = false;
                    r.rejection_s = 0.0;
                }
            } else if !r.recovering {
                r.rejection_s += dt;
                if r.rejection_s > rej.timeout_s {
                    r.recovering = true;
                } else {
                    rejected = true;
                }
            }
        }
        if rejected {
            self.counters.acc_rejected += 1;
        }
        let acc = (!rejected).then_some(&s.acc);
        // Lost samples (a radio drop-out): one step over the gap with this sample's rate would
        // tilt the estimate by rate × gap (8° for 0.3 s at 0.5 rad/s, while walking); the rate
        // is bridged linearly from the previous sample in steps of the sampling period instead.
        let missing = (dt / r.ts).round() as usize;
        if let (Some(previous), true) = (r.last_gyr, missing >= 2) {
            self.counters.bridged_samples += missing as u64 - 1;
            let sub_dt = dt / missing as f64;
            for k in 1..missing {
                let w = k as f64 / missing as f64;
                let between = previous + (gyr - previous) * w;
                match &mut r.filter {
                    Filter::Madgwick(f) => f.update_imu(&between, None, sub_dt),
                    Filter::Mahony(f) => f.update(&between, None, None, sub_dt),
                    Filter::BasicVqf(f) => f.update_gyr(&between, sub_dt),
                }
            }
            dt = sub_dt;
        }
        r.last_gyr = Some(gyr);
        match &mut r.filter {
            Filter::Madgwick(f) => match mag {
                Some(m) => f.update_marg(&gyr, acc, &m, dt),
                None => f.update_imu(&gyr, acc, dt),
            },
            Filter::Mahony(f) => f.update(&gyr, acc, mag.as_ref(), dt),
            Filter::BasicVqf(f) => {
                f.update_gyr(&gyr, dt);
                if let Some(a) = acc {
                    f.update_acc(a);
                }
                if let Some(m) = mag {
                    f.update_mag(&m);
                }
            }
        }
        let q = current(&r.filter, use_mag);
        if !q.coords.iter().all(|v| v.is_finite()) {
            // NaN would stay in the filter for ever: start again rather than publish it.
            self.counters.filter_restarts += 1;
            self.running = None;
            return None;
        }
        let bias = match &r.filter {
            Filter::Mahony(f) => bias + f.bias,
            _ => bias,
        };
        let at_rest = r.rest.as_ref().is_some_and(|x| x.at_rest);
        let state = if r.recovering {
            State::Degraded
        } else if at_rest {
            State::AtRest
        } else if s.t_s - r.started_t < 1.0 {
            State::Initializing
        } else {
            State::Converged
        };
        let earth_acc = quat::rotate(&q, &s.acc) - Vec3::new(0.0, 0.0, r.gravity);
        Some(Estimate {
            t_s: s.t_s,
            q,
            gyr_bias: bias,
            gyr: s.gyr - bias,
            earth_acc,
            state,
            acc_rejected: rejected,
        })
    }
}

/// The filter's current orientation in our convention (ENU when the magnetometer is used).
fn current(filter: &Filter, use_mag: bool) -> Quat {
    match filter {
        Filter::Madgwick(f) if use_mag => quat::about_vertical(NWU_TO_ENU, &f.q),
        Filter::Madgwick(f) => f.q,
        Filter::Mahony(f) => f.q,
        Filter::BasicVqf(f) if use_mag => f.quat_9d(),
        Filter::BasicVqf(f) => f.quat_6d(),
    }
}

impl gait_model::Operator for OrientationEstimator {
    type Input = ImuSample;
    type Output = Estimate;

    fn push(&mut self, sample: ImuSample, out: &mut Vec<Estimate>) {
        self.push_into(sample, out);
    }

    fn finish(&mut self, out: &mut Vec<Estimate>) {
        out.extend(OrientationEstimator::finish(self));
    }
}

#[cfg(test)]
mod tests;
