//! `gait-bench-live`: how soon a live contact is out, and how often the early contact is
//! what the final one says. On every `*.imu.csv` of the given folders (default: mobgap-lab and
//! ipol-patients), the event detector node's two cores in process, fed sample by sample as the
//! bus delivers them: the latency of each contact (the stamp of the sample whose arrival
//! published it minus the contact's time — what the node adds on top is microseconds), and the
//! early contacts confirmed, retracted and missed against the final stream, with their sides.
//!
//!     cargo run --release -p gait-bench --bin gait-bench-live [-- FOLDER...]
use std::path::PathBuf;

use clap::Parser;
use gait_analysis::pipeline::motion;
use gait_events::{Detection, DetectorParams, EarlyContacts, EventDetector, EventKind, early};
use gait_model::Operator;
use gait_orientation::estimator::{Algorithm, EstimatorConfig, OrientationEstimator};

#[derive(Parser)]
struct Cli {
    /// Folders of `*.imu.csv` recordings
    #[arg(default_values = ["../shared/data/mobgap-lab", "../shared/data/ipol-patients"])]
    folders: Vec<PathBuf>,
}

#[derive(Default)]
struct Tally {
    final_latency: Vec<f64>,
    early_latency: Vec<f64>,
    /// |early − final| of the confirmed contacts.
    offsets: Vec<f64>,
    finals: u64,
    counters: gait_events::EarlyCounters,
}

impl Tally {
    fn add(&mut self, other: &Tally) {
        self.final_latency.extend(&other.final_latency);
        self.early_latency.extend(&other.early_latency);
        self.offsets.extend(&other.offsets);
        self.finals += other.finals;
        let (a, b) = (&mut self.counters, other.counters);
        a.published += b.published;
        a.confirmed += b.confirmed;
        a.sides_revised += b.sides_revised;
        a.retracted += b.retracted;
        a.missed += b.missed;
    }
}

fn run(samples: &[gait_model::ImuSample], tally: &mut Tally) {
    // The detector's input, as the node gets it from the orientation filter.
    let mut orientation = OrientationEstimator::new(EstimatorConfig::improved(Algorithm::BasicVqf));
    let mut estimates = Vec::new();
    for s in samples {
        Operator::push(&mut orientation, *s, &mut estimates);
    }
    Operator::finish(&mut orientation, &mut estimates);
    let params = DetectorParams::default();
    let mut detector = EventDetector::new(params);
    let mut early = EarlyContacts::new(&params);
    let (mut detections, mut earlies) = (Vec::new(), Vec::new());
    for (i, est) in estimates.iter().enumerate() {
        let (m, _) = motion(est);
        early.push(m, &mut earlies);
        detector.push_into(m, &mut detections);
        if i + 1 == estimates.len() {
            early.finish(&mut earlies);
            detections.extend(detector.finish());
        }
        // The final contacts after the early ones of the same sample, as the node sends them.
        for d in detections.drain(..) {
            let Detection::Event(e) = d else { continue };
            if e.kind != EventKind::InitialContact {
                continue;
            }
            tally.finals += 1;
            tally.final_latency.push(e.decided_at_s - e.t_s);
            if let Some(index) = early.revise(&e).confirms
                && let Some(x) = earlies.iter().rev().find(|x| x.index == index)
            {
                tally.offsets.push((x.t_s - e.t_s).abs());
            }
        }
    }
    early.close();
    tally
        .early_latency
        .extend(earlies.iter().map(|e| e.decided_at_s - e.t_s));
    let one = Tally {
        counters: early.counters,
        ..Tally::default()
    };
    tally.add(&one);
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let p = early::early_params(&DetectorParams::default());
    println!(
        "early contacts: hop {} s, look-ahead {} s, sides voted by the contacts before; same contact within ±{} s",
        p.hop_s,
        p.lookahead_s,
        early::SAME_CONTACT_S
    );
    println!(
        "{:<16} {:>5} {:>6} {:>8} {:>6} {:>8} {:>7} {:>9} {:>9} {:>9} {:>9}",
        "data",
        "files",
        "finals",
        "early",
        "missed",
        "retract",
        "side ok",
        "early p50",
        "early p99",
        "final p50",
        "final p99"
    );
    let mut total = Tally::default();
    for folder in &cli.folders {
        let mut files: Vec<PathBuf> = std::fs::read_dir(folder)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", folder.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.to_string_lossy().ends_with(".imu.csv"))
            .collect();
        files.sort();
        let mut tally = Tally::default();
        for f in &files {
            let input = gait_io::read_input(f, &Default::default())?;
            run(&input.samples, &mut tally);
        }
        print_row(
            &folder.file_name().unwrap_or_default().to_string_lossy(),
            files.len(),
            &mut tally,
        );
        total.add(&tally);
    }
    print_row("all", 0, &mut total);
    println!(
        "confirmed early contacts: |early - final| median {:.0} ms, p95 {:.0} ms; early max latency {:.2} s",
        1e3 * quantile(&mut total.offsets, 0.5),
        1e3 * quantile(&mut total.offsets, 0.95),
        quantile(&mut total.early_latency, 1.0)
    );
    Ok(())
}

fn print_row(name: &str, files: usize, t: &mut Tally) {
    let c = t.counters;
    let side_ok = 1.0 - c.sides_revised as f64 / c.confirmed.max(1) as f64;
    println!(
        "{:<16} {:>5} {:>6} {:>8} {:>6} {:>8} {:>7.3} {:>8.2}s {:>8.2}s {:>8.2}s {:>8.2}s",
        name,
        files,
        t.finals,
        c.published,
        format!("{:.1}%", 100.0 * c.missed as f64 / t.finals.max(1) as f64),
        format!(
            "{:.1}%",
            100.0 * c.retracted as f64 / c.published.max(1) as f64
        ),
        side_ok,
        quantile(&mut t.early_latency, 0.5),
        quantile(&mut t.early_latency, 0.99),
        quantile(&mut t.final_latency, 0.5),
        quantile(&mut t.final_latency, 0.99),
    );
}
