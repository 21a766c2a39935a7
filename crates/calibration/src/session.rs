//! A synthetic calibration session with known sensor errors: holds in varied poses joined by
//! smooth rotations about fixed axes (exactly integrable), as the thesis recommends doing by
//! hand ("as many, and as varied, holds as possible"). Used by the tests, and by the simulator.
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::fong::{STANDARD_GRAVITY, Triad};

/// The true errors: raw = inverse(matrix)·true + bias (the inverse of the calibration model).
#[derive(Debug, Clone, Copy)]
pub struct SensorErrors {
    pub acc: Triad,
    pub gyr: Triad,
    pub acc_noise_mps2: f64,
    pub gyr_noise_radps: f64,
}

pub struct Session {
    pub fs: f64,
    pub acc: Vec<[f64; 3]>,
    pub gyr: Vec<[f64; 3]>,
    /// The holds, `[start, end)` sample indices.
    pub holds: Vec<(usize, usize)>,
}

/// Deterministic pseudo-random numbers (SplitMix64) and Gaussian noise.
pub struct Rng(pub u64);
impl Rng {
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn gauss(&mut self) -> f64 {
        let (u1, u2) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// `poses` holds of `hold_s`, each followed by a `move_s` rotation of 60–150° about a random axis.
pub fn generate(
    errors: &SensorErrors,
    poses: usize,
    hold_s: f64,
    move_s: f64,
    fs: f64,
    seed: u64,
) -> Session {
    let mut rng = Rng(seed);
    let acc_inv = Matrix3::from_row_slice(&errors.acc.matrix.concat())
        .try_inverse()
        .unwrap_or_else(Matrix3::identity);
    let gyr_inv = Matrix3::from_row_slice(&errors.gyr.matrix.concat())
        .try_inverse()
        .unwrap_or_else(Matrix3::identity);
    let (ba, bg) = (
        Vector3::from(errors.acc.bias),
        Vector3::from(errors.gyr.bias),
    );
    // Orientation of the sensor in the world (sensor → world).
    let mut attitude = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.1);
    let gravity_world = Vector3::new(0.0, 0.0, STANDARD_GRAVITY);
    let mut session = Session {
        fs,
        acc: vec![],
        gyr: vec![],
        holds: vec![],
    };
    let push = |session: &mut Session,
                attitude: &UnitQuaternion<f64>,
                omega: Vector3<f64>,
                rng: &mut Rng| {
        let f = attitude.inverse() * gravity_world;
        let noise = |rng: &mut Rng, s: f64| Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()) * s;
        let a = acc_inv * f + ba + noise(rng, errors.acc_noise_mps2);
        let w = gyr_inv * omega + bg + noise(rng, errors.gyr_noise_radps);
        session.acc.push([a.x, a.y, a.z]);
        session.gyr.push([w.x, w.y, w.z]);
    };
    let hold = (hold_s * fs).round() as usize;
    let moves = (move_s * fs).round() as usize;
    for k in 0..poses {
        let start = session.acc.len();
        for _ in 0..hold {
            push(&mut session, &attitude, Vector3::zeros(), &mut rng);
        }
        session.holds.push((start, session.acc.len()));
        if k + 1 == poses {
            break;
        }
        let axis = Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()).normalize();
        let total = (60.0 + 90.0 * rng.uniform()).to_radians();
        let start_attitude = attitude;
        let t_move = moves as f64 / fs;
        for j in 1..=moves {
            // θ(t) = Θ (t/T − sin(2πt/T)/2π): rate zero at both ends, exact rotation about `axis`.
            let t = j as f64 / fs;
            let x = t / t_move;
            let theta =
                total * (x - (2.0 * std::f64::consts::PI * x).sin() / (2.0 * std::f64::consts::PI));
            let rate = total / t_move * (1.0 - (2.0 * std::f64::consts::PI * x).cos());
            attitude = start_attitude * UnitQuaternion::from_scaled_axis(axis * theta);
            push(&mut session, &attitude, axis * rate, &mut rng);
        }
    }
    session
}
