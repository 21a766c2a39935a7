//! Quaternion helpers on nalgebra's `Quaternion` (Hamilton product, w first in our arrays).
use nalgebra::{Quaternion, Vector3};

pub type Quat = Quaternion<f64>;
pub type Vec3 = Vector3<f64>;

pub const IDENTITY: Quat = Quaternion::new(1.0, 0.0, 0.0, 0.0);

/// Rotates `v` by the unit quaternion `q`: q ⊗ (0, v) ⊗ q*.
pub fn rotate(q: &Quat, v: &Vec3) -> Vec3 {
    let p = q * Quat::from_imag(*v) * q.conjugate();
    p.imag()
}

/// Rotates `v` by the inverse of `q`.
pub fn rotate_inverse(q: &Quat, v: &Vec3) -> Vec3 {
    rotate(&q.conjugate(), v)
}

pub fn normalized(q: Quat) -> Quat {
    let n = q.norm();
    if n > f64::EPSILON { q / n } else { q }
}

/// (w, x, y, z).
pub fn to_array(q: &Quat) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

pub fn from_array(a: [f64; 4]) -> Quat {
    Quat::new(a[0], a[1], a[2], a[3])
}

/// Rotation by `angle` (rad) about the earth's vertical, applied on the earth side: R_z(angle) ⊗ q.
pub fn about_vertical(angle: f64, q: &Quat) -> Quat {
    let (s, c) = (angle / 2.0).sin_cos();
    Quat::new(c, 0.0, 0.0, s) * q
}

/// Orientation (sensor -> earth, z up) whose z axis matches the measured specific force `acc`
/// (gravity reaction) and, with a magnetometer, whose y axis points to magnetic north (ENU).
/// Without `mag` the heading is zero (the sensor's x axis projected on the horizontal points east).
pub fn from_gravity(acc: &Vec3, mag: Option<&Vec3>) -> Option<Quat> {
    let z = acc.try_normalize(1e-9)?;
    // East = north x up; without a magnetometer use the sensor's x axis as "east".
    let east = match mag {
        Some(m) => m.cross(&z).try_normalize(1e-9)?,
        None => {
            let x = Vec3::x();
            let e = x - z * z.dot(&x);
            match e.try_normalize(1e-6) {
                Some(e) => e,
                None => (Vec3::y() - z * z.dot(&Vec3::y())).try_normalize(1e-9)?,
            }
        }
    };
    let north = z.cross(&east);
    // Rows of the sensor -> earth matrix are the earth axes in sensor coordinates.
    let r = nalgebra::Matrix3::from_rows(&[east.transpose(), north.transpose(), z.transpose()]);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
    Some(*q.quaternion())
}

/// Inclination and heading errors (rad) of `estimate` against `reference` (both sensor -> earth),
/// as BROAD defines them: from the error quaternion in the earth frame, estimate ⊗ reference*.
pub fn errors(estimate: &Quat, reference: &Quat) -> (f64, f64, f64) {
    let d = normalized(normalized(*estimate) * normalized(*reference).conjugate());
    let total = 2.0 * d.w.abs().clamp(0.0, 1.0).acos();
    let heading = 2.0 * (d.k / d.w).abs().atan();
    let inclination = 2.0 * (d.w * d.w + d.k * d.k).sqrt().clamp(0.0, 1.0).acos();
    (total, heading, inclination)
}

/// Heading (rad) of the earth-frame error quaternion estimate ⊗ reference*: the rotation about
/// the vertical that would bring the reference's earth frame onto the estimate's.
pub fn heading_offset(estimate: &Quat, reference: &Quat) -> f64 {
    let d = normalized(*estimate) * normalized(*reference).conjugate();
    2.0 * d.k.atan2(d.w)
}

/// Pelvis angles (rad) of a body -> earth quaternion, intrinsic z-y'-x'' (yaw, pitch, roll):
/// returns (roll about x = obliquity, pitch about y = tilt, yaw about z = rotation).
pub fn euler_zyx(q: &Quat) -> (f64, f64, f64) {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    (roll, pitch, yaw)
}

/// The earth's vertical in the sensor frame (a unit vector: the sensor's tilt, whatever its
/// mounting): the third row of the rotation q (body → earth, w first), the row [`yaw_rate`] takes
/// the angular velocity's vertical part from.
pub fn up_in_sensor(q: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = q;
    [
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ]
}

/// The earth-frame horizontal part of `earth` (x, y; z dropped) in the sensor's axes: R(q)ᵀ·(x, y, 0)
/// (q = body → earth, w first). The trunk's sway in a frame that turns with the body.
pub fn horizontal_in_sensor(q: [f64; 4], earth: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let (ex, ey) = (earth[0], earth[1]);
    [
        (1.0 - 2.0 * (y * y + z * z)) * ex + 2.0 * (x * y + w * z) * ey,
        2.0 * (x * y - w * z) * ex + (1.0 - 2.0 * (x * x + z * z)) * ey,
        2.0 * (x * z + w * y) * ex + 2.0 * (y * z - w * x) * ey,
    ]
}

/// Angular velocity about the earth's vertical: z of q ⊗ ω ⊗ q* (q = body → earth, w first).
/// The node and the offline pipeline both call this, so their inputs are the same to the bit.
pub fn yaw_rate(q: [f64; 4], gyr: [f64; 3]) -> f64 {
    let [w, x, y, z] = q;
    2.0 * (x * z - w * y) * gyr[0]
        + 2.0 * (y * z + w * x) * gyr[1]
        + (1.0 - 2.0 * (x * x + y * y)) * gyr[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_gravity_levels_the_sensor() {
        let acc = Vec3::new(1.0, -2.0, 9.5);
        let q = from_gravity(&acc, None).unwrap();
        let up = rotate(&q, &acc.normalize());
        assert!((up - Vec3::z()).norm() < 1e-12, "{up}");
        let mag = Vec3::new(0.3, 20.0, -40.0);
        let q = from_gravity(&acc, Some(&mag)).unwrap();
        let m = rotate(&q, &mag);
        assert!(m.x.abs() < 1e-9 && m.y > 0.0, "{m}");
    }

    #[test]
    fn errors_split_heading_from_inclination() {
        let q = about_vertical(0.3, &IDENTITY);
        let (total, heading, incl) = errors(&q, &IDENTITY);
        assert!((total - 0.3).abs() < 1e-12 && (heading - 0.3).abs() < 1e-12 && incl < 1e-9);
        assert!((heading_offset(&q, &IDENTITY) - 0.3).abs() < 1e-12);
        let tilt = Quat::new((0.1f64).cos(), (0.1f64).sin(), 0.0, 0.0);
        let (_, heading, incl) = errors(&tilt, &IDENTITY);
        assert!(heading < 1e-12 && (incl - 0.2).abs() < 1e-12);
    }

    #[test]
    fn euler_angles_of_known_rotations() {
        let roll = Quat::new((0.2f64).cos(), (0.2f64).sin(), 0.0, 0.0);
        let (r, p, y) = euler_zyx(&roll);
        assert!((r - 0.4).abs() < 1e-12 && p.abs() < 1e-12 && y.abs() < 1e-12);
        let yaw = about_vertical(-1.0, &IDENTITY);
        assert!((euler_zyx(&yaw).2 + 1.0).abs() < 1e-12);
    }

    #[test]
    fn horizontal_in_sensor_is_the_inverse_rotation_of_the_horizontal_part() {
        let q = normalized(Quat::new(0.9, 0.2, -0.3, 0.25));
        let earth = Vec3::new(1.5, -0.7, 9.0);
        let expected = rotate_inverse(&q, &Vec3::new(earth.x, earth.y, 0.0));
        let got = horizontal_in_sensor(to_array(&q), [earth.x, earth.y, earth.z]);
        for k in 0..3 {
            assert!((got[k] - expected[k]).abs() < 1e-12, "{got:?} {expected}");
        }
    }
}
