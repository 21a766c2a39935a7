use super::*;
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/allan-reference")
        .join(name)
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

#[test]
fn nbs14_matches_stable32() {
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(data("NBS14.json")).unwrap()).unwrap();
    let freq: Vec<f64> = json["frequency"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let phase: Vec<f64> = json["phase"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let e = &json["expected"];
    for (overlapping, name) in [(false, "adev"), (true, "oadev")] {
        for x in [phase_from_rate(&freq, 1.0), phase.clone()] {
            let curve = deviation_from_phase(&x, 1.0, &[1, 2], overlapping);
            for (p, key) in curve.iter().zip(["tau_1", "tau_2"]) {
                let want = e[name][key].as_f64().unwrap();
                assert!(
                    rel(p.deviation, want) < 1e-4,
                    "{name} {key}: {} vs {want}",
                    p.deviation
                );
            }
        }
    }
}

/// Rows `AF Tau # Alpha MinSigma Sigma MaxSigma` of a Stable32 table.
fn stable32(name: &str) -> Vec<(usize, usize, f64)> {
    std::fs::read_to_string(data(name))
        .unwrap()
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (
                f[0].parse().unwrap(),
                f[2].parse().unwrap(),
                f[5].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn phase_dat_matches_the_stable32_tables() {
    let phase: Vec<f64> = std::fs::read_to_string(data("PHASE.DAT"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.trim().parse().unwrap())
        .collect();
    assert_eq!(phase.len(), 1001);
    let mut checked = 0;
    for (table, overlapping) in [
        ("phase_dat_oadev.txt", true),
        ("phase_dat_oadev_octave.txt", true),
        ("phase_dat_adev.txt", false),
        ("phase_dat_adev_octave.txt", false),
    ] {
        for (af, n, sigma) in stable32(table) {
            let p = deviation_from_phase(&phase, 1.0, &[af], overlapping)[0];
            assert_eq!(p.terms, n, "{table} AF {af}: number of terms");
            // The tables carry 5 significant digits.
            assert!(
                rel(p.deviation, sigma) < 1e-4,
                "{table} AF {af}: {} vs {sigma}",
                p.deviation
            );
            checked += 1;
        }
    }
    assert!(checked > 250, "{checked}");
}

#[test]
fn tau_sets() {
    assert_eq!(averaging_factors(20, TauSet::Octave), vec![1, 2, 4, 8]);
    assert_eq!(averaging_factors(9, TauSet::All), vec![1, 2, 3, 4]);
    let d = averaging_factors(100_000, TauSet::Decade);
    assert_eq!(&d[..12], &[1, 2, 3, 4, 5, 6, 8, 10, 13, 16, 20, 25]);
    assert!(d.windows(2).all(|w| w[0] < w[1]));
}

/// Deterministic Gaussian noise (Box–Muller on a SplitMix64 stream).
struct Gauss(u64);
impl Gauss {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn next(&mut self) -> f64 {
        let (u1, u2) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// Flicker (1/f) rate noise with one-sided PSD B²/(π f), the spectrum whose Allan deviation
/// is flat at 0.664·B; shaped in the frequency domain.
fn flicker(n: usize, fs: f64, b: f64, g: &mut Gauss) -> Vec<f64> {
    use rustfft::{FftPlanner, num_complex::Complex};
    let mut spectrum: Vec<Complex<f64>> = vec![Complex::new(0.0, 0.0); n];
    let df = fs / n as f64;
    for k in 1..n / 2 {
        let f = k as f64 * df;
        let psd = b * b / (std::f64::consts::PI * f);
        // Amplitude so that the periodogram of the real series has this one-sided PSD.
        let amp = (psd * fs * n as f64 / 4.0).sqrt();
        let c = Complex::new(g.next() * amp, g.next() * amp);
        spectrum[k] = c;
        spectrum[n - k] = c.conj();
    }
    FftPlanner::new().plan_fft_inverse(n).process(&mut spectrum);
    spectrum.iter().map(|c| c.re / n as f64).collect()
}

#[test]
fn synthetic_noise_terms_are_recovered_within_10_percent() {
    // 58 h at 10 Hz: long enough for the +½ slope to show beyond the flicker floor.
    let fs = 10.0;
    let n = 1 << 21;
    let (arw, bias, rrw) = (1e-4, 1e-4, 5e-6); // rad/√s, rad/s, rad/s/√s
    let mut g = Gauss(42);
    let pink = flicker(n, fs, bias, &mut g);
    let mut walk = 0.0;
    let rate: Vec<f64> = pink
        .iter()
        .map(|p| {
            walk += rrw / fs.sqrt() * g.next();
            arw * fs.sqrt() * g.next() + p + walk
        })
        .collect();
    // Each term alone, then all together.
    let white_only: Vec<f64> = (0..n).map(|_| arw * fs.sqrt() * g.next()).collect();
    let t = noise_terms(&oadev(&white_only, fs, TauSet::Decade));
    assert!(rel(t.random_walk.unwrap(), arw) < 0.10, "{t:?}");
    let t = noise_terms(&oadev(&pink, fs, TauSet::Decade));
    assert!(rel(t.bias_instability.unwrap(), bias) < 0.10, "{t:?}");
    let t = noise_terms(&oadev(&rate, fs, TauSet::Decade));
    eprintln!(
        "combined: ARW {:+.1} %, BI {:+.1} %, RRW {:+.1} %",
        (t.random_walk.unwrap() / arw - 1.0) * 100.0,
        (t.bias_instability.unwrap() / bias - 1.0) * 100.0,
        (t.rate_random_walk.unwrap() / rrw - 1.0) * 100.0
    );
    assert!(rel(t.random_walk.unwrap(), arw) < 0.10, "ARW {t:?}");
    assert!(rel(t.bias_instability.unwrap(), bias) < 0.10, "BI {t:?}");
    assert!(rel(t.rate_random_walk.unwrap(), rrw) < 0.10, "RRW {t:?}");
}
