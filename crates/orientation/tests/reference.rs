//! Agreement with independent implementations on the same input (tests/reference/, made by
//! tests/e2e/orientation_reference.py): Madgwick and Mahony from the Python `ahrs` package 0.4,
//! BasicVQF from the authors' C++ (PyPI `vqf` 2.1). Every filter starts from the identity and is
//! updated with every sample; the agreement must hold to 1e-6 on every quaternion component.
use std::path::{Path, PathBuf};

use gait_orientation::filters::{BasicVqf, Madgwick, Mahony};
use gait_orientation::quat::{Quat, Vec3};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference")
}

struct Input {
    acc: Vec<Vec3>,
    gyr: Vec<Vec3>,
    mag: Vec<Vec3>,
}

fn input() -> Input {
    let file = std::fs::File::open(dir().join("input.imu.csv")).unwrap();
    let reader = gait_io::CsvReader::new(file).unwrap();
    let mut input = Input {
        acc: vec![],
        gyr: vec![],
        mag: vec![],
    };
    for s in reader {
        let s = s.unwrap();
        input.acc.push(Vec3::from(s.acc_mps2));
        input.gyr.push(Vec3::from(s.gyr_radps));
        input.mag.push(Vec3::from(s.mag_ut.unwrap()));
    }
    input
}

fn reference(name: &str) -> Vec<Quat> {
    let mut reader = csv::Reader::from_path(dir().join(format!("{name}.csv"))).unwrap();
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            let v: Vec<f64> = (1..5).map(|i| r[i].parse().unwrap()).collect();
            Quat::new(v[0], v[1], v[2], v[3])
        })
        .collect()
}

/// Largest component difference, the sign of q chosen per sample (q and −q are one rotation).
fn max_difference(ours: &[Quat], theirs: &[Quat]) -> f64 {
    assert_eq!(ours.len(), theirs.len());
    ours.iter()
        .zip(theirs)
        .map(|(a, b)| {
            let d1 = (a.coords - b.coords).amax();
            let d2 = (a.coords + b.coords).amax();
            d1.min(d2)
        })
        .fold(0.0, f64::max)
}

const FS: f64 = 100.0;

fn check(name: &str, ours: Vec<Quat>) {
    let d = max_difference(&ours, &reference(name));
    println!(
        "{name}: max component difference {d:.2e} over {} samples",
        ours.len()
    );
    assert!(d < 1e-6, "{name}: {d:e}");
}

#[test]
fn madgwick_imu_and_marg_match_ahrs() {
    let input = input();
    let mut f = Madgwick::new(0.1);
    let imu: Vec<Quat> = (0..input.acc.len())
        .map(|i| {
            f.update_imu(&input.gyr[i], Some(&input.acc[i]), 1.0 / FS);
            f.q
        })
        .collect();
    check("madgwick-imu", imu);
    let mut f = Madgwick::new(0.1);
    let marg: Vec<Quat> = (0..input.acc.len())
        .map(|i| {
            f.update_marg(&input.gyr[i], Some(&input.acc[i]), &input.mag[i], 1.0 / FS);
            f.q
        })
        .collect();
    check("madgwick-marg", marg);
}

#[test]
fn mahony_imu_and_marg_match_ahrs() {
    let input = input();
    for (name, with_mag) in [("mahony-imu", false), ("mahony-marg", true)] {
        // The references use ahrs's defaults k_P = 1, k_I = 0.3 (the integral term is exercised).
        let mut f = Mahony::new(1.0, 0.3);
        let q: Vec<Quat> = (0..input.acc.len())
            .map(|i| {
                let mag = with_mag.then_some(&input.mag[i]);
                f.update(&input.gyr[i], Some(&input.acc[i]), mag, 1.0 / FS);
                f.q
            })
            .collect();
        check(name, q);
    }
}

#[test]
fn basic_vqf_matches_the_authors_implementation() {
    let input = input();
    let mut f = BasicVqf::new(3.0, 9.0, 1.0 / FS);
    let (mut q6, mut q9) = (Vec::new(), Vec::new());
    for i in 0..input.acc.len() {
        f.update_gyr(&input.gyr[i], 1.0 / FS);
        f.update_acc(&input.acc[i]);
        f.update_mag(&input.mag[i]);
        q6.push(f.quat_6d());
        q9.push(f.quat_9d());
    }
    check("basic-vqf-6d", q6);
    check("basic-vqf-9d", q9);
}

#[test]
fn a_changed_gain_is_detected() {
    // The comparison can fail: Madgwick with β 1 % off leaves the 1e-6 band.
    let input = input();
    let mut f = Madgwick::new(0.101);
    let q: Vec<Quat> = (0..input.acc.len())
        .map(|i| {
            f.update_imu(&input.gyr[i], Some(&input.acc[i]), 1.0 / FS);
            f.q
        })
        .collect();
    assert!(max_difference(&q, &reference("madgwick-imu")) > 1e-5);
}
