//! The published orientation filters, each exactly as its paper (and the reference code) states it.
//! Every filter's quaternion is sensor -> earth (v_earth = q ⊗ v ⊗ q*), earth z up.
use crate::quat::{IDENTITY, Quat, Vec3, normalized, rotate, rotate_inverse};

/// Madgwick, Harrison & Vaidyanathan 2011 / Madgwick 2010 report: gradient-descent filter.
/// IMU (eq. 25-26, 33) and MARG (eq. 31-32, 45-46) updates with the magnetic reference
/// b = (0, bx, 0, bz) taken from the rotated measurement, with bx = ‖h_xy‖ (not the factor-2
/// error of the widely copied C code). Its earth frame is x = magnetic north, z up (NWU).
#[derive(Debug, Clone)]
pub struct Madgwick {
    pub q: Quat,
    pub beta: f64,
}

impl Madgwick {
    pub fn new(beta: f64) -> Self {
        Madgwick { q: IDENTITY, beta }
    }

    fn rate(&self, gyr: &Vec3) -> Quat {
        (self.q * Quat::from_imag(*gyr)) * 0.5
    }

    fn step(&mut self, q_dot: Quat, dt: f64) {
        self.q = normalized(self.q + q_dot * dt);
    }

    /// One IMU update; an all-zero accelerometer sample gives a gyroscope-only step.
    pub fn update_imu(&mut self, gyr: &Vec3, acc: Option<&Vec3>, dt: f64) {
        let mut q_dot = self.rate(gyr);
        if let Some(a) = acc.and_then(|a| a.try_normalize(0.0)) {
            let (qw, qx, qy, qz) = (self.q.w, self.q.i, self.q.j, self.q.k);
            let f = [
                2.0 * (qx * qz - qw * qy) - a.x,
                2.0 * (qw * qx + qy * qz) - a.y,
                2.0 * (0.5 - qx * qx - qy * qy) - a.z,
            ];
            let j = [
                [-2.0 * qy, 2.0 * qz, -2.0 * qw, 2.0 * qx],
                [2.0 * qx, 2.0 * qw, 2.0 * qz, 2.0 * qy],
                [0.0, -4.0 * qx, -4.0 * qy, 0.0],
            ];
            q_dot -= self.beta * gradient(&j, &f);
        }
        self.step(q_dot, dt);
    }

    /// One MARG update; falls back to the IMU update without a usable magnetometer sample.
    pub fn update_marg(&mut self, gyr: &Vec3, acc: Option<&Vec3>, mag: &Vec3, dt: f64) {
        let (Some(a), Some(m)) = (
            acc.and_then(|a| a.try_normalize(0.0)),
            mag.try_normalize(0.0),
        ) else {
            return self.update_imu(gyr, acc, dt);
        };
        let mut q_dot = self.rate(gyr);
        let h = rotate(&self.q, &m);
        let bx = (h.x * h.x + h.y * h.y).sqrt();
        let bz = h.z;
        let (qw, qx, qy, qz) = (self.q.w, self.q.i, self.q.j, self.q.k);
        let f = [
            2.0 * (qx * qz - qw * qy) - a.x,
            2.0 * (qw * qx + qy * qz) - a.y,
            2.0 * (0.5 - qx * qx - qy * qy) - a.z,
            2.0 * bx * (0.5 - qy * qy - qz * qz) + 2.0 * bz * (qx * qz - qw * qy) - m.x,
            2.0 * bx * (qx * qy - qw * qz) + 2.0 * bz * (qw * qx + qy * qz) - m.y,
            2.0 * bx * (qw * qy + qx * qz) + 2.0 * bz * (0.5 - qx * qx - qy * qy) - m.z,
        ];
        let j = [
            [-2.0 * qy, 2.0 * qz, -2.0 * qw, 2.0 * qx],
            [2.0 * qx, 2.0 * qw, 2.0 * qz, 2.0 * qy],
            [0.0, -4.0 * qx, -4.0 * qy, 0.0],
            [
                -2.0 * bz * qy,
                2.0 * bz * qz,
                -4.0 * bx * qy - 2.0 * bz * qw,
                -4.0 * bx * qz + 2.0 * bz * qx,
            ],
            [
                -2.0 * bx * qz + 2.0 * bz * qx,
                2.0 * bx * qy + 2.0 * bz * qw,
                2.0 * bx * qx + 2.0 * bz * qz,
                -2.0 * bx * qw + 2.0 * bz * qy,
            ],
            [
                2.0 * bx * qy,
                2.0 * bx * qz - 4.0 * bz * qx,
                2.0 * bx * qw - 4.0 * bz * qy,
                2.0 * bx * qx,
            ],
        ];
        q_dot -= self.beta * gradient(&j, &f);
        self.step(q_dot, dt);
    }
}

/// Normalised gradient Jᵀf of the objective (zero when f or Jᵀf vanishes).
fn gradient<const N: usize>(j: &[[f64; 4]; N], f: &[f64; N]) -> Quat {
    let mut g = [0.0; 4];
    for (row, fi) in j.iter().zip(f) {
        for (gk, jk) in g.iter_mut().zip(row) {
            *gk += jk * fi;
        }
    }
    let q = Quat::new(g[0], g[1], g[2], g[3]);
    let n = q.norm();
    if n > 0.0 {
        q / n
    } else {
        Quat::new(0.0, 0.0, 0.0, 0.0)
    }
}

/// Mahony, Hamel & Pflimlin 2008: explicit complementary filter with bias (eq. 32, 48):
/// ω_mes = Σ v_i × v̂_i, ḃ = −k_I ω_mes, q̇ = ½ q ⊗ (ω − b + k_P ω_mes). With a magnetometer the
/// reference field is (0, ‖h_xy‖, h_z): its earth frame is ENU (y = magnetic north).
#[derive(Debug, Clone)]
pub struct Mahony {
    pub q: Quat,
    pub k_p: f64,
    pub k_i: f64,
    pub bias: Vec3,
}

impl Mahony {
    pub fn new(k_p: f64, k_i: f64) -> Self {
        Mahony {
            q: IDENTITY,
            k_p,
            k_i,
            bias: Vec3::zeros(),
        }
    }

    pub fn update(&mut self, gyr: &Vec3, acc: Option<&Vec3>, mag: Option<&Vec3>, dt: f64) {
        let mut omega = *gyr;
        if let Some(a) = acc.and_then(|a| a.try_normalize(0.0)) {
            let v_a = rotate_inverse(&self.q, &Vec3::z());
            let mut omega_mes = a.cross(&v_a);
            if let Some(m) = mag.and_then(|m| m.try_normalize(0.0)) {
                let h = rotate(&self.q, &m);
                let reference = Vec3::new(0.0, (h.x * h.x + h.y * h.y).sqrt(), h.z);
                if let Some(v_m) = rotate_inverse(&self.q, &reference).try_normalize(0.0) {
                    omega_mes += m.cross(&v_m);
                }
            }
            self.bias -= self.k_i * omega_mes * dt;
            omega = omega - self.bias + self.k_p * omega_mes;
        }
        let q_dot = (self.q * Quat::from_imag(omega)) * 0.5;
        self.q = normalized(self.q + q_dot * dt);
    }
}

/// Second-order Butterworth low-pass with the time constant convention of VQF
/// (f_c = √2 / (2π τ)), started from the mean of the samples of its first τ seconds.
#[derive(Debug, Clone)]
pub struct LowPass3 {
    b: [f64; 3],
    a: [f64; 2],
    tau: f64,
    ts: f64,
    state: [[f64; 2]; 3],
    warm: Option<(u32, Vec3)>,
    pub last: Vec3,
}

impl LowPass3 {
    pub fn new(tau: f64, ts: f64) -> Self {
        let fc = (std::f64::consts::SQRT_2 / (2.0 * std::f64::consts::PI)) / tau;
        let c = (std::f64::consts::PI * fc * ts).tan();
        let d = c * c + std::f64::consts::SQRT_2 * c + 1.0;
        let b0 = c * c / d;
        LowPass3 {
            b: [b0, 2.0 * b0, b0],
            a: [
                2.0 * (c * c - 1.0) / d,
                (1.0 - std::f64::consts::SQRT_2 * c + c * c) / d,
            ],
            tau,
            ts,
            state: [[0.0; 2]; 3],
            warm: Some((0, Vec3::zeros())),
            last: Vec3::zeros(),
        }
    }

    pub fn push(&mut self, x: &Vec3) -> Vec3 {
        if let Some((n, sum)) = &mut self.warm {
            *n += 1;
            *sum += x;
            self.last = *sum / f64::from(*n);
            if f64::from(*n) * self.ts >= self.tau {
                // Steady state for a constant input equal to the mean (scipy's lfilter_zi).
                for (s, x0) in self.state.iter_mut().zip(self.last.iter()) {
                    *s = [x0 * (1.0 - self.b[0]), x0 * (self.b[2] - self.a[1])];
                }
                self.warm = None;
            }
            return self.last;
        }
        for (i, s) in self.state.iter_mut().enumerate() {
            let y = self.b[0] * x[i] + s[0];
            s[0] = self.b[1] * x[i] - self.a[0] * y + s[1];
            s[1] = self.b[2] * x[i] - self.a[1] * y;
            self.last[i] = y;
        }
        self.last
    }
}

/// 1 − e^(−Ts/τ): the gain of a first-order filter with time constant τ.
pub fn gain_from_tau(tau: f64, ts: f64) -> f64 {
    if tau < 0.0 {
        0.0
    } else if tau == 0.0 {
        1.0
    } else {
        1.0 - (-ts / tau).exp()
    }
}

/// BasicVQF (Laidig & Seel 2023, "VQF: Highly accurate IMU orientation estimation with bias
/// estimation and magnetic disturbance rejection", Inf. Fusion 91, section 3 without the bias
/// estimation and disturbance rejection): strapdown gyroscope integration; the accelerometer
/// low-pass filtered in the almost-inertial frame (τ_acc) corrects the inclination; the
/// magnetometer corrects a separate heading offset δ (τ_mag). Earth frame ENU.
#[derive(Debug, Clone)]
pub struct BasicVqf {
    pub tau_acc: f64,
    pub tau_mag: f64,
    pub gyr_quat: Quat,
    pub acc_quat: Quat,
    pub delta: f64,
    acc_lp: LowPass3,
    k_mag: f64,
    k_mag_init: f64,
    mag_ts: f64,
}

impl BasicVqf {
    pub fn new(tau_acc: f64, tau_mag: f64, ts: f64) -> Self {
        BasicVqf {
            tau_acc,
            tau_mag,
            gyr_quat: IDENTITY,
            acc_quat: IDENTITY,
            delta: 0.0,
            acc_lp: LowPass3::new(tau_acc, ts),
            k_mag: gain_from_tau(tau_mag, ts),
            k_mag_init: 1.0,
            mag_ts: ts,
        }
    }

    pub fn update_gyr(&mut self, gyr: &Vec3, dt: f64) {
        let n = gyr.norm();
        if n > f64::EPSILON {
            let (s, c) = (n * dt / 2.0).sin_cos();
            let step = Quat::from_parts(c, gyr * (s / n));
            self.gyr_quat = normalized(self.gyr_quat * step);
        }
    }

    pub fn update_acc(&mut self, acc: &Vec3) {
        if *acc == Vec3::zeros() {
            return;
        }
        let inertial = rotate(&self.gyr_quat, acc);
        let filtered = self.acc_lp.push(&inertial);
        let mut e = rotate(&self.acc_quat, &filtered);
        if let Some(n) = e.try_normalize(f64::EPSILON) {
            e = n;
        }
        let qw = ((e.z + 1.0) / 2.0).sqrt();
        let correction = if qw > 1e-6 {
            Quat::new(qw, 0.5 * e.y / qw, -0.5 * e.x / qw, 0.0)
        } else {
            Quat::new(0.0, 1.0, 0.0, 0.0)
        };
        self.acc_quat = normalized(correction * self.acc_quat);
    }

    pub fn update_mag(&mut self, mag: &Vec3) {
        if *mag == Vec3::zeros() {
            return;
        }
        let earth = rotate(&self.quat_6d(), mag);
        let disagreement = wrap_pi(earth.x.atan2(earth.y) - self.delta);
        let mut k = self.k_mag;
        if self.k_mag_init != 0.0 {
            // Gain at least 1/N over the first samples, until t > τ_mag: fast initial convergence.
            k = k.max(self.k_mag_init);
            self.k_mag_init /= self.k_mag_init + 1.0;
            if self.k_mag_init * self.tau_mag < self.mag_ts {
                self.k_mag_init = 0.0;
            }
        }
        self.delta = wrap_pi(self.delta + k * disagreement);
    }

    pub fn quat_6d(&self) -> Quat {
        self.acc_quat * self.gyr_quat
    }

    pub fn quat_9d(&self) -> Quat {
        crate::quat::about_vertical(self.delta, &self.quat_6d())
    }
}

fn wrap_pi(a: f64) -> f64 {
    use std::f64::consts::PI;
    if a > PI {
        a - 2.0 * PI
    } else if a < -PI {
        a + 2.0 * PI
    } else {
        a
    }
}
