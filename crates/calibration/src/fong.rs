//! In-field calibration without equipment (Fong, Ong & Nee 2008; the formulation of Tedaldi,
//! Pretto & Menegatti 2014): the unit is held still in many poses with moves in between.
//!
//! - Accelerometer: `a = T·K·(a_raw − b)`, T upper unitriangular (3 misalignments; the body
//!   frame is tied to the accelerometer's axes), K diagonal scale, b bias — fitted so that the
//!   mean of every static pose has |a| = g.
//! - Gyroscope: bias = mean over the static poses; `ω = T_g·K_g·(ω_raw − b_g)` with T_g a full
//!   misalignment (6) to the accelerometer frame and K_g scale (3) — fitted so that the gravity
//!   direction of each pose, rotated by the integrated gyroscope through the following move,
//!   matches the measured gravity direction of the next pose.
//!
//! Both fits use Levenberg–Marquardt (the `levenberg-marquardt` crate, a MINPACK port).
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Matrix3, Owned, UnitQuaternion, Vector3};

pub const STANDARD_GRAVITY: f64 = 9.80665;

/// A calibrated triad: `calibrated = matrix · (raw − bias)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Triad {
    pub matrix: [[f64; 3]; 3],
    pub bias: [f64; 3],
}

impl Triad {
    pub const IDENTITY: Triad = Triad {
        matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        bias: [0.0; 3],
    };

    pub fn apply(&self, raw: [f64; 3]) -> [f64; 3] {
        let m = Matrix3::from_row_slice(&self.matrix.concat());
        let v = m * (Vector3::from(raw) - Vector3::from(self.bias));
        [v.x, v.y, v.z]
    }
}

fn acc_matrix(p: &[f64]) -> Matrix3<f64> {
    let t = Matrix3::new(1.0, -p[0], p[1], 0.0, 1.0, -p[2], 0.0, 0.0, 1.0);
    t * Matrix3::from_diagonal(&Vector3::new(p[3], p[4], p[5]))
}

fn gyr_matrix(q: &[f64]) -> Matrix3<f64> {
    let t = Matrix3::new(1.0, -q[0], q[1], q[2], 1.0, -q[3], -q[4], q[5], 1.0);
    t * Matrix3::from_diagonal(&Vector3::new(q[6], q[7], q[8]))
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// Least squares over a residual function, with a forward-difference Jacobian.
struct Problem<'a> {
    params: DVector<f64>,
    residual: &'a dyn Fn(&[f64]) -> Vec<f64>,
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.params.copy_from(x);
    }
    fn params(&self) -> DVector<f64> {
        self.params.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        let r = (self.residual)(self.params.as_slice());
        r.iter()
            .all(|v| v.is_finite())
            .then(|| DVector::from_vec(r))
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let p = self.params.as_slice().to_vec();
        let r0 = (self.residual)(&p);
        let mut j = DMatrix::zeros(r0.len(), p.len());
        for k in 0..p.len() {
            let h = 1e-7 * p[k].abs().max(1e-3);
            let mut q = p.clone();
            q[k] += h;
            let r1 = (self.residual)(&q);
            for (i, (a, b)) in r1.iter().zip(&r0).enumerate() {
                j[(i, k)] = (a - b) / h;
            }
        }
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

fn solve(initial: Vec<f64>, residual: &dyn Fn(&[f64]) -> Vec<f64>) -> (Vec<f64>, bool, f64) {
    let problem = Problem {
        params: DVector::from_vec(initial),
        residual,
    };
    let (problem, report) = LevenbergMarquardt::new()
        .with_patience(200)
        .minimize(problem);
    let rms = {
        let r = residual(problem.params.as_slice());
        (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt()
    };
    (
        problem.params.as_slice().to_vec(),
        report.termination.was_successful(),
        rms,
    )
}

/// A static pose: mean accelerometer and gyroscope readings (raw SI) over the interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub acc: [f64; 3],
    pub gyr: [f64; 3],
    pub start: usize,
    pub end: usize,
}

/// Mean readings of each static interval `[start, end)`.
pub fn poses(acc: &[[f64; 3]], gyr: &[[f64; 3]], intervals: &[(usize, usize)]) -> Vec<Pose> {
    intervals
        .iter()
        .filter(|(s, e)| e > s && *e <= acc.len())
        .map(|&(s, e)| {
            let n = (e - s) as f64;
            let mean = |x: &[[f64; 3]]| -> [f64; 3] {
                std::array::from_fn(|k| x[s..e].iter().map(|v| v[k]).sum::<f64>() / n)
            };
            Pose {
                acc: mean(acc),
                gyr: mean(gyr),
                start: s,
                end: e,
            }
        })
        .collect()
}

/// Result of an accelerometer fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccFit {
    pub triad: Triad,
    pub converged: bool,
    /// RMS of g − |a| over the poses, m/s².
    pub residual_rms: f64,
}

pub fn fit_accelerometer(poses: &[Pose], g: f64) -> AccFit {
    let residual = |p: &[f64]| -> Vec<f64> {
        let m = acc_matrix(p);
        let b = Vector3::new(p[6], p[7], p[8]);
        poses
            .iter()
            .map(|pose| g - (m * (Vector3::from(pose.acc) - b)).norm())
            .collect()
    };
    // Start from the scale that makes the median pose read g (raw counts work too).
    let mut norms: Vec<f64> = poses.iter().map(|p| Vector3::from(p.acc).norm()).collect();
    norms.sort_by(f64::total_cmp);
    let s0 = norms
        .get(norms.len() / 2)
        .map_or(1.0, |n| if *n > 0.0 { g / n } else { 1.0 });
    let (p, converged, residual_rms) =
        solve(vec![0.0, 0.0, 0.0, s0, s0, s0, 0.0, 0.0, 0.0], &residual);
    AccFit {
        triad: Triad {
            matrix: rows(&acc_matrix(&p)),
            bias: [p[6], p[7], p[8]],
        },
        converged,
        residual_rms,
    }
}

/// Result of a gyroscope fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyrFit {
    pub triad: Triad,
    pub converged: bool,
    /// RMS of the gravity-direction mismatch after each move (unit vectors, ≈ radians).
    pub residual_rms: f64,
}

/// Integrates ω (already calibrated, rad/s) over samples `from..to` at `fs` (trapezoid rates):
/// the rotation of the sensor frame at `to` relative to the frame at `from`.
fn integrate(
    omega: impl Fn(usize) -> Vector3<f64>,
    from: usize,
    to: usize,
    fs: f64,
) -> UnitQuaternion<f64> {
    let mut q = UnitQuaternion::identity();
    let dt = 1.0 / fs;
    for j in from..to {
        let w = (omega(j) + omega(j + 1)) * 0.5;
        q *= UnitQuaternion::from_scaled_axis(w * dt);
    }
    q
}

pub fn fit_gyroscope(gyr: &[[f64; 3]], fs: f64, poses: &[Pose], acc: &Triad) -> GyrFit {
    let n = poses.len().max(1) as f64;
    let bias: [f64; 3] = std::array::from_fn(|k| poses.iter().map(|p| p.gyr[k]).sum::<f64>() / n);
    let b = Vector3::from(bias);
    let down: Vec<Vector3<f64>> = poses
        .iter()
        .map(|p| Vector3::from(acc.apply(p.acc)).normalize())
        .collect();
    let residual = |q: &[f64]| -> Vec<f64> {
        let m = gyr_matrix(q);
        let mut r = Vec::with_capacity(3 * poses.len());
        for k in 0..poses.len().saturating_sub(1) {
            // From the last sample of pose k to the first of pose k+1: the move between them.
            let (from, to) = (poses[k].end - 1, poses[k + 1].start.min(gyr.len() - 1));
            if to <= from {
                continue;
            }
            let rot = integrate(|j| m * (Vector3::from(gyr[j]) - b), from, to, fs);
            // Gravity is fixed in the world: in the new frame it is the old one rotated back.
            let predicted = rot.inverse() * down[k];
            let e = down[k + 1] - predicted;
            r.extend([e.x, e.y, e.z]);
        }
        r
    };
    let (q, converged, residual_rms) =
        solve(vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0], &residual);
    GyrFit {
        triad: Triad {
            matrix: rows(&gyr_matrix(&q)),
            bias,
        },
        converged,
        residual_rms,
    }
}

/// How well the poses constrain the fit: the smallest eigenvalue of the mean outer product of
/// the gravity directions (1/3 for directions spread evenly, 0 when they lie in a plane).
pub fn pose_spread(poses: &[Pose]) -> f64 {
    let mut m = Matrix3::zeros();
    for p in poses {
        let u = Vector3::from(p.acc).normalize();
        m += u * u.transpose();
    }
    m /= poses.len().max(1) as f64;
    m.symmetric_eigenvalues().min()
}

#[cfg(test)]
mod tests;
