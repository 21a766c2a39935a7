use super::*;

/// Deterministic standard normal numbers (SplitMix64 + Box–Muller).
struct Gaussian(u64);

impl Gaussian {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn next(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A still unit, mounted tilted, for `seconds` at 238 Hz with a constant gyroscope bias.
fn still_record(seconds: f64, bias_dps: f64) -> (Quat, Vec<ImuSample>) {
    let fs = 238.0;
    let truth = crate::quat::normalized(Quat::new(1.0, 0.09, -0.05, 0.3));
    let gravity_in_sensor = quat::rotate_inverse(&truth, &Vec3::new(0.0, 0.0, 9.81));
    let bias = Vec3::repeat(bias_dps.to_radians());
    let mut rng = Gaussian(11);
    let n = (seconds * fs) as usize;
    let samples = (0..n)
        .map(|i| {
            let mut noise = |s: f64| Vec3::new(rng.next(), rng.next(), rng.next()) * s;
            ImuSample {
                t_s: i as f64 / fs,
                acc: gravity_in_sensor + noise(0.02),
                gyr: bias + noise(0.004),
                mag: None,
            }
        })
        .collect();
    (truth, samples)
}

/// Largest inclination error after the first `settle_s` seconds, and its change from then
/// to the end (the drift), degrees.
fn inclination_errors(
    config: EstimatorConfig,
    truth: &Quat,
    samples: &[ImuSample],
    settle_s: f64,
) -> (f64, f64) {
    let mut core = OrientationEstimator::new(config);
    let mut errors = Vec::new();
    for s in samples {
        for e in core.push(*s) {
            if e.t_s >= settle_s {
                errors.push(quat::errors(&e.q, truth).2.to_degrees());
            }
        }
    }
    let max = errors.iter().copied().fold(0.0, f64::max);
    let drift = errors.last().copied().unwrap_or(f64::NAN) - errors[0];
    (max, drift)
}

#[test]
fn ten_still_minutes_with_half_a_degree_per_second_of_bias() {
    let (truth, samples) = still_record(600.0, 0.5);
    for algorithm in [Algorithm::BasicVqf, Algorithm::Madgwick, Algorithm::Mahony] {
        let (max, drift) =
            inclination_errors(EstimatorConfig::improved(algorithm), &truth, &samples, 0.0);
        let (max_pub, drift_pub) = inclination_errors(
            EstimatorConfig::published(algorithm),
            &truth,
            &samples,
            30.0,
        );
        println!(
            "{:<10} improved: max inclination error {max:.3}° (drift {drift:+.3}°); published, after 30 s: max {max_pub:.3}° (drift {drift_pub:+.3}°)",
            algorithm.name()
        );
        assert!(max < 0.5, "{}: {max}°", algorithm.name());
    }
}

#[test]
fn without_rest_bias_the_same_record_tilts_the_estimate() {
    // The check above can fail: BasicVQF without the rest-bias estimator settles ~1.5° off
    // (bias × τ_acc) on the same record.
    let (truth, samples) = still_record(120.0, 0.5);
    let config = EstimatorConfig {
        rest: None,
        ..EstimatorConfig::improved(Algorithm::BasicVqf)
    };
    let (max, _) = inclination_errors(config, &truth, &samples, 30.0);
    assert!(max > 0.5, "{max}");
}

#[test]
fn bad_samples_are_counted_not_used() {
    let mut core = OrientationEstimator::new(EstimatorConfig::improved(Algorithm::BasicVqf));
    let (_, samples) = still_record(1.0, 0.0);
    let mut out = 0;
    for (i, s) in samples.iter().enumerate() {
        let mut s = *s;
        if i % 50 == 7 {
            s.acc.x = f64::NAN;
        }
        out += core.push(s).len();
    }
    out += core.finish().len();
    let skipped = core.counters.skipped_non_finite as usize;
    assert!(skipped >= 4);
    assert_eq!(out + skipped, samples.len());
}

#[test]
fn lost_samples_are_bridged_by_the_angular_velocity() {
    // Turning about the vertical at a rate ramping 0.5 rad/s²; 0.3 s of samples lost.
    let record = |lost: &dyn Fn(usize) -> bool| {
        let mut core = OrientationEstimator::new(EstimatorConfig {
            rest: None,
            ..EstimatorConfig::improved(Algorithm::BasicVqf)
        });
        let mut last = None;
        for i in (0..300).filter(|&i| !lost(i)) {
            let t = i as f64 / 100.0;
            let s = ImuSample {
                t_s: t,
                acc: Vec3::new(0.0, 0.0, 9.81),
                gyr: Vec3::new(0.0, 0.0, 0.5 * t),
                mag: None,
            };
            last = core.push(s).last().map(|e| e.q).or(last);
        }
        (last.expect("estimates"), core.counters.bridged_samples)
    };
    let (whole, _) = record(&|_| false);
    let (gappy, bridged) = record(&|i| (150..180).contains(&i));
    assert_eq!(bridged, 30);
    // One step over the gap at the last rate would be off by ½·0.5·0.3² ≈ 0.02 rad.
    let off = quat::heading_offset(&gappy, &whole).abs();
    assert!(off < 1e-3, "{off} rad");
}

#[test]
fn a_record_shorter_than_the_init_window_still_gets_estimates() {
    let (_, samples) = still_record(0.05, 0.0);
    let mut core = OrientationEstimator::new(EstimatorConfig::improved(Algorithm::Madgwick));
    let mut n: usize = samples.iter().map(|s| core.push(*s).len()).sum();
    n += core.finish().len();
    assert_eq!(n, samples.len());
}
