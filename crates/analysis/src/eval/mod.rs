//! `gait analyze-eval`: `gait analyze`'s pipeline on recordings with a gait reference (the
//! mobgap-lab format: `*.imu.csv` + `*.reference.json` with INDIP and Stereophoto walking bouts),
//! scored per trial and overall.
//!
//! Matching: a detected contact and a reference contact match when they are within ±0.25 s
//! (Mobilise-D's 0.5 s window centred on the reference), one to one, closest pairs first; only
//! detections within the span a reference bout annotates (its first to last contact of that
//! kind, ±0.5 s) count, since the references annotate walking bouts only. A stride matches when
//! its start and end contacts both match. A bout matches the reference bout it overlaps most;
//! the Mobilise-D figures also count only bouts whose overlap is at least 80 % of both
//! (`WB_OVERLAP`), as its published full-pipeline results do.
mod matching;
mod reference;
mod score;
mod table;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use gait_io::ReadOptions;
use gait_model::AxisMap;
use gait_model::formats::AnalysisFile;

use crate::analyze::{AnalysisOptions, Run, analyze_file_with, config};

pub use reference::analysis_from_file;
pub use score::{Agreement, Detection, Errors, Score, TrialScore};
pub use table::format_table;

use matching::agreement;
use reference::RefBout;
use score::score;

pub const TOLERANCE_S: f64 = 0.25;
/// The reference systems scored, in the order of the table: mobgap-lab's INDIP and Stereophoto,
/// ipol-patients' foot sensors.
pub const SYSTEMS: [&str; 3] = ["INDIP", "Stereophoto", "FootIMU"];
/// Mobilise-D's walking-bout matching (mobgap `categorize_intervals`, Kirk et al. 2024): a
/// detected bout matches a reference bout when their overlap is ≥ 80 % of each.
pub const WB_OVERLAP: f64 = 0.8;
/// A trial's contacts of one foot whose median lag between the two references is at least this
/// are listed (a third of the contacts' tolerance: more than the references' usual spread).
const SIDE_LAG_S: f64 = 0.05;

#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Folder with *.imu.csv and *.reference.json (e.g. ../shared/data/mobgap-lab)
    #[arg(default_value = "../shared/data/mobgap-lab")]
    pub dir: PathBuf,
    /// Sensor axes of the recordings [default: the mobgap convention]
    #[arg(long, default_value = "x=up,y=right,z=forward")]
    pub axes: AxisMap,
    /// Ignore --axes: the vertical from gravity and forward from the walking, as for a sensor
    /// mounted in an unknown orientation
    #[arg(long, conflicts_with = "axes")]
    pub infer_axes: bool,
    /// Step-length multiplier (default: the analysis default)
    #[arg(long)]
    pub step_factor: Option<f64>,
    /// The pendulum length of participants whose reference gives neither their sensor's height
    /// nor their body height (ipol-patients), m
    #[arg(long)]
    pub leg_length: Option<f64>,
    /// Score analyses already made (gait-analysis/1 JSON files named TRIAL.json, e.g. another
    /// tool's output) instead of running ours
    #[arg(long)]
    pub analyses: Option<PathBuf>,
    /// Write every figure as JSON
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Score the contacts a live display shows first (the event detector's early contacts,
    /// within a second) instead of the final ones
    #[arg(long, conflicts_with = "analyses")]
    pub early_contacts: bool,
}

pub fn evaluate(args: &EvalArgs) -> anyhow::Result<Vec<TrialScore>> {
    let mut trials: Vec<PathBuf> = std::fs::read_dir(&args.dir)
        .with_context(|| format!("cannot read {}", args.dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".reference.json"))
        .collect();
    trials.sort();
    if trials.is_empty() {
        bail!("{}: no *.reference.json files", args.dir.display());
    }
    if let Some(output) = &args.json {
        // Every file it reads lies in the two folders.
        for dir in std::iter::once(&args.dir).chain(&args.analyses) {
            let read: Vec<PathBuf> = std::fs::read_dir(dir)
                .with_context(|| format!("cannot read {}", dir.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .collect();
            let read: Vec<&Path> = read.iter().map(PathBuf::as_path).collect();
            gait_io::refuse_overwriting_inputs(output, &read)?;
        }
    }
    let results = crate::orientation::per_file_in_parallel(&trials, |t| evaluate_trial(t, args))?;
    let results: Vec<TrialScore> = results.into_iter().flatten().collect();
    if let Some(path) = &args.json {
        gait_io::write_atomically(path, &serde_json::to_vec_pretty(&results)?)?;
    }
    Ok(results)
}

fn evaluate_trial(reference: &Path, args: &EvalArgs) -> anyhow::Result<Vec<TrialScore>> {
    let name = reference
        .file_name()
        .map(|n| {
            n.to_string_lossy()
                .trim_end_matches(".reference.json")
                .to_owned()
        })
        .unwrap_or_default();
    let imu = reference.with_file_name(format!("{name}.imu.csv"));
    let text = std::fs::read_to_string(reference)
        .with_context(|| format!("cannot read {}", reference.display()))?;
    // Written by Python's json: NaN for missing values, which strict JSON has no word for.
    let text = text.replace(": NaN", ": null");
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not JSON", reference.display()))?;
    // The pendulum's leg length: the sensor's height, else from the body height (as `--height`).
    let participant = &json["participant"];
    let (leg_length, height) = match (
        participant["sensor_height_m"].as_f64(),
        participant["height_m"].as_f64(),
    ) {
        (Some(leg), _) => (Some(leg), None),
        (None, Some(height)) => (None, Some(height)),
        (None, None) => match args.leg_length {
            Some(leg) => (Some(leg), None),
            None => bail!(
                "{}: the participant has neither sensor_height_m nor height_m (the leg length of the step-length model): give --leg-length",
                reference.display()
            ),
        },
    };
    let axes = (!args.infer_axes).then_some(args.axes);
    let mut analyze = AnalysisOptions {
        axes,
        device: None,
        leg_length,
        height,
        step_factor: gait_parameters::EstimatorParams::default().step_length_factor,
        filter: default_filter(),
    };
    if let Some(k) = args.step_factor {
        analyze.step_factor = k;
    }
    let config = config(&analyze)?;
    let analysis = match &args.analyses {
        Some(dir) => {
            let path = dir.join(format!("{name}.json"));
            let bytes =
                std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
            let file = AnalysisFile::from_slice(&bytes)
                .with_context(|| format!("{} is not a gait-analysis/1 file", path.display()))?;
            analysis_from_file(&file)
        }
        // The trials already run one thread each.
        None => analyze_file_with(
            &imu,
            &ReadOptions {
                axes,
                ..ReadOptions::default()
            },
            &config,
            Run {
                early_contacts: args.early_contacts,
                ..Run::default()
            },
        )?,
    }
    // The references are stamped on the CSV's own t_s.
    .on_input_clock();
    let mut out = Vec::new();
    let mut by_system = Vec::new();
    // A walk of known length (ipol-patients: 20 m): the reported bouts' steps against it.
    let known_distance = json["trial"]["distance_m"]
        .as_f64()
        .map(|known| (crate::analyze::walked_m(&analysis), known));
    for system in SYSTEMS {
        let bouts: Vec<RefBout> = match json["systems"]
            .get(system)
            .and_then(|s| s.get("walking_bouts"))
        {
            Some(v) => serde_json::from_value(v.clone())
                .with_context(|| format!("{}: {system} walking bouts", reference.display()))?,
            None => continue,
        };
        if bouts.is_empty() {
            continue;
        }
        out.push(TrialScore {
            trial: name.clone(),
            system: system.into(),
            score: score(&analysis, &bouts, config.parameters.max_step_s),
            references: None,
            known_distance,
        });
        by_system.push(bouts);
    }
    if let ([indip, stereo], [_, stereo_row]) = (&by_system[..], &mut out[..]) {
        stereo_row.references = Some(agreement(indip, stereo));
    }
    Ok(out)
}

fn default_filter() -> crate::orientation::FilterArgs {
    use clap::Parser;
    #[derive(clap::Parser)]
    struct Defaults {
        #[command(flatten)]
        filter: crate::orientation::FilterArgs,
    }
    Defaults::parse_from(["defaults"]).filter
}
