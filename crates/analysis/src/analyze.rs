//! `gait analyze`: a recording or an IMU CSV → events, steps, strides, walking bouts, pelvis
//! curves; JSON, CSV tables and a readable summary.
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::orientation::FilterArgs;
use anyhow::{Context, bail};
use gait_events::{DetectorParams, EventKind, Side};
use gait_io::{ReadOptions, refuse_overwriting_inputs, stream_input, stream_input_threaded};
use gait_model::AxisMap;
use gait_model::formats::AnalysisFile;
use gait_parameters::EstimatorParams;
use gait_parameters::estimator::Stat;
use gait_parameters::session::{Session, Summary};

use crate::pipeline::{Analysis, AnalysisConfig, Pipeline};
pub use crate::tables::{TABLES, left_out_reason, write_tables};

#[derive(clap::Args, Debug, Clone)]
pub struct AnalyzeArgs {
    /// Recordings (.mcap with gait.v1.ImuCalibrated) or IMU CSVs (t_s, acc_*_mps2, gyr_*_rads[, mag_*_ut]), or folders of them: several inputs are analysed at once on every core (--out)
    #[arg(required = true, num_args = 1..)]
    pub inputs: Vec<PathBuf>,
    /// Write the whole analysis as JSON (one input)
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write events.csv, steps.csv, strides.csv, bouts.csv, turns.csv and pelvis_cycles.csv into this folder (one input)
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Several inputs: write NAME.json of each and sessions.csv (one row per input) into this folder
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Several inputs: also write each input's CSV tables into OUT/NAME/
    #[arg(long, requires = "out")]
    pub tables: bool,
    /// Several inputs: analyses at once [default: the machine's cores]
    #[arg(long)]
    pub jobs: Option<usize>,
    /// The input is a walk of this known distance, m (e.g. 20 for a 10 m walk, U-turn and back):
    /// the step-length factor is fitted to it, for this person's other walks (one input)
    #[arg(long, conflicts_with = "step_factor")]
    pub known_distance: Option<f64>,
    #[command(flatten)]
    pub options: AnalysisOptions,
}

/// How every input is analysed.
#[derive(clap::Args, Debug, Clone)]
pub struct AnalysisOptions {
    /// Where each sensor axis points in the body (x forward, y left, z up); needed for the pelvis angles only
    #[arg(long)]
    pub axes: Option<AxisMap>,
    /// A recording of several units (one recorder for the lab): analyse this unit's stream (its id in gait/ID/…)
    #[arg(long, value_name = "ID")]
    pub device: Option<String>,
    /// Height of the sensor above the floor when standing (the pendulum length), m [default: 0.6 × --height, else 1.0]
    #[arg(long, conflicts_with = "height")]
    pub leg_length: Option<f64>,
    /// The patient's height, m: the sensor height is taken as 0.6 × height (mobgap-lab: 0.58–0.62)
    #[arg(long)]
    pub height: Option<f64>,
    /// Multiplier of the inverted pendulum's step length
    #[arg(long, default_value_t = EstimatorParams::default().step_length_factor)]
    pub step_factor: f64,
    /// Orientation filter (the node's options)
    #[command(flatten)]
    pub filter: FilterArgs,
}

impl AnalysisOptions {
    /// How the inputs are read.
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions {
            axes: self.axes,
            fs: self.filter.fs,
            device: self.device.clone(),
        }
    }
}

/// The pendulum length from --leg-length or --height.
pub fn leg_length(leg_length: Option<f64>, height: Option<f64>) -> anyhow::Result<f64> {
    if let Some(h) = height
        && !(h.is_finite() && (0.8..=2.5).contains(&h))
    {
        bail!("--height {h}: give the patient's height in metres (0.8–2.5)");
    }
    let l = leg_length.unwrap_or_else(|| {
        height.map_or(EstimatorParams::default().leg_length_m, |h| {
            SENSOR_HEIGHT_RATIO * h
        })
    });
    if !(l.is_finite() && (0.3..=1.5).contains(&l)) {
        bail!("--leg-length {l}: give the sensor's height above the floor in metres (0.3–1.5)");
    }
    Ok(l)
}

/// Sensor height / body height of mobgap-lab's participants (0.606, 0.617, 0.580).
pub const SENSOR_HEIGHT_RATIO: f64 = 0.6;

/// Step-length factors taken (a fitted one of a slow, shuffling walk reaches 3).
pub const STEP_FACTORS: std::ops::RangeInclusive<f64> = 0.3..=4.0;
/// How far the population factor is off on people it was not fitted to: a walk's distance by
/// 12.5 % on average in 110 trials of 19 healthy adults (an independent check), by 5, 14 and 17 %
/// in the three 20 m walks of ipol-patients (`gait analyze … --known-distance 20` prints them).
const UNCERTAIN_LENGTHS: &str = "step lengths use the population factor: on people it was not fitted to, a walk's distance was off by 12.5 % on average (healthy adults) and by 3-24 % in patients' 20 m walks; fit this person's factor with --known-distance on a walk of known length";

/// Why no side is sure without the body axes (the confidence's bound: `docs/gait-analysis.md`).
pub const SIDES_WITHOUT_AXES: &str = "without --axes which way is right is weighed from the pelvis's yaw rate (McCamley's rule, true of about 85 % of people) and the walk's forward (the inverted pendulum's): sides are sure where the two agree, about 0.77 where they do not; give --axes for surer sides";

/// The distance of the steps of the reported walking bouts (those of the JSON and the tables).
pub fn walked_m(a: &Analysis) -> f64 {
    let bouts: BTreeSet<u64> = a.bouts.iter().map(|b| b.index).collect();
    a.steps
        .iter()
        .filter(|s| bouts.contains(&s.bout) && s.length_m.is_finite())
        .map(|s| s.length_m)
        .sum()
}

/// Fits the step-length factor to a walk of known distance (lengths are proportional to it).
pub fn fitted_step_factor(a: &Analysis, factor: f64, known_m: f64) -> anyhow::Result<f64> {
    if !(known_m.is_finite() && (2.0..=2000.0).contains(&known_m)) {
        bail!("--known-distance {known_m}: give the walk's length in metres (2–2000)");
    }
    let walked = walked_m(a);
    if walked <= 0.0 {
        bail!("--known-distance: no step was measured in the input, so there is nothing to fit");
    }
    let fitted = factor * known_m / walked;
    if !STEP_FACTORS.contains(&fitted) {
        bail!(
            "--known-distance {known_m}: the steps found add up to {walked:.1} m, a factor of {fitted:.2} (outside {}–{}); is this the whole walk, and the distance right?",
            STEP_FACTORS.start(),
            STEP_FACTORS.end()
        );
    }
    Ok(fitted)
}

pub fn config(args: &AnalysisOptions) -> anyhow::Result<AnalysisConfig> {
    let leg_length_m = leg_length(args.leg_length, args.height)?;
    if !(args.step_factor.is_finite() && STEP_FACTORS.contains(&args.step_factor)) {
        bail!(
            "--step-factor {}: expected a multiplier between {} and {}",
            args.step_factor,
            STEP_FACTORS.start(),
            STEP_FACTORS.end()
        );
    }
    let orientation = args.filter.config()?;
    Ok(AnalysisConfig {
        orientation,
        detector: DetectorParams::default(),
        parameters: EstimatorParams {
            leg_length_m,
            step_length_factor: args.step_factor,
            ..EstimatorParams::default()
        },
    })
}

/// How [`analyze_file_with`] runs.
#[derive(Debug, Clone, Copy, Default)]
pub struct Run {
    /// Keep the vertical-acceleration trace (the report's plot).
    pub trace: bool,
    /// Read the input on a thread of its own (one file at a time: the reading and the
    /// analysis overlap); a folder's files run one thread each instead.
    pub reader_thread: bool,
    /// A spinner on a terminal for long inputs.
    pub progress: bool,
    /// The live node's early contacts in place of the final ones (`gait analyze-eval
    /// --early-contacts`: how right what a live display shows first is).
    pub early_contacts: bool,
}

/// Runs the analysis of `input`: its reading on a second thread, a spinner on long inputs.
pub fn analyze_file(
    input: &Path,
    read: &ReadOptions,
    config: &AnalysisConfig,
) -> anyhow::Result<Analysis> {
    let run = Run {
        reader_thread: true,
        progress: true,
        ..Run::default()
    };
    analyze_file_with(input, read, config, run)
}

/// [`analyze_file`] as `run` says.
pub fn analyze_file_with(
    input: &Path,
    read: &ReadOptions,
    config: &AnalysisConfig,
    run: Run,
) -> anyhow::Result<Analysis> {
    // Sample by sample from the file: memory stays bounded however long the recording is.
    let big = std::fs::metadata(input).is_ok_and(|m| m.len() > 50_000_000);
    let bar = if run.progress && big && std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        indicatif::ProgressBar::new_spinner()
            .with_message("samples analysed")
            .with_style(
                indicatif::ProgressStyle::with_template("{spinner} {human_pos} {msg} ({per_sec})")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
            )
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut pipeline = Pipeline::new(config);
    if run.trace {
        pipeline = pipeline.keep_trace();
    }
    if run.early_contacts {
        pipeline = pipeline.with_early_contacts(&config.detector);
    }
    let mut i = 0u64;
    let each = |s: gait_io::InputSample| {
        pipeline.push_input(s);
        i += 1;
        if i.is_multiple_of(100_000) {
            bar.set_position(i);
        }
    };
    let read = if run.reader_thread {
        stream_input_threaded(input, read, each)?
    } else {
        stream_input(input, read, each)?
    };
    bar.finish_and_clear();
    let mut analysis = pipeline.finish();
    analysis.read_from(&read);
    Ok(analysis)
}

pub(crate) fn side(s: Side) -> &'static str {
    match s {
        Side::Left => "left",
        Side::Right => "right",
        Side::Unknown => "unknown",
    }
}

/// The analysis as its file (`gait-analysis/1`): times in seconds from the start of the input;
/// only what belongs to a reported walking bout (events of 1–3 isolated steps are left out).
pub fn analysis_file(a: &Analysis, input: &Path, config: &AnalysisConfig) -> AnalysisFile {
    use gait_model::formats::analysis::*;
    let bouts: BTreeSet<u64> = a.bouts.iter().map(|b| b.index).collect();
    let stat = |s: &Stat| StatRecord {
        mean: finite(s.mean),
        n: s.count,
        sd: finite(s.sd),
    };
    let optional = |v: Option<f64>| v.and_then(finite);
    let s = summary(a);
    let (_, sure, unsure) = side_certainty(a);
    AnalysisFile {
        bouts: a
            .bouts
            .iter()
            .map(|b| BoutRecord {
                cadence_steps_per_min: finite(b.cadence_steps_per_min),
                double_support_s: stat(&b.double_support_s),
                end_s: b.end_s,
                index: b.index,
                n_steps: b.n_steps,
                n_strides: b.n_strides,
                pelvis_cycle: b
                    .pelvis
                    .iter()
                    .map(|c| CycleRecord {
                        angle: c.angle.to_owned(),
                        cycles: c.cycles,
                        mean_deg: c.mean_deg.iter().map(|v| finite(*v)).collect(),
                        sd_deg: c.sd_deg.iter().map(|v| finite(*v)).collect(),
                        side: c.side,
                    })
                    .collect(),
                stance_percent: stat(&b.stance_percent),
                stance_s: stat(&b.stance_s),
                start_s: b.start_s,
                step_length_asymmetry_percent: finite(b.step_length_asymmetry_percent),
                step_length_m: stat(&b.step_length_m),
                step_time_asymmetry_percent: finite(b.step_time_asymmetry_percent),
                step_time_cv_percent: finite(b.step_time_cv_percent),
                step_time_s: stat(&b.step_time_s),
                stride_length_m: finite(b.stride_length_m.mean),
                stride_length_sd_m: finite(b.stride_length_m.sd),
                stride_time_s: stat(&b.stride_time_s),
                swing_s: stat(&b.swing_s),
                turns: a.turns_overlapping(b.start_s, b.end_s, true).len(),
                walking_speed_mps: finite(b.walking_speed_mps),
            })
            .collect(),
        duration_s: a.duration_s,
        events: a
            .events
            .iter()
            .filter(|e| bouts.contains(&e.bout))
            .map(|e| EventRecord {
                bout: e.bout,
                side: e.side,
                side_confidence: finite(e.side_confidence),
                t_s: e.t_s,
                kind: match e.kind {
                    EventKind::InitialContact => EventType::InitialContact,
                    EventKind::FinalContact => EventType::FinalContact,
                },
            })
            .collect(),
        format: AnalysisFormat::V1,
        input: input.file_name().map(|n| n.to_string_lossy().into_owned()),
        input_gaps: InputGaps {
            interpolated_samples: a.detector.interpolated_samples,
            long_gaps: a.detector.long_gaps,
            max_gap_s: config.detector.max_gap_s,
            skipped_samples: a.detector.skipped_non_finite + a.input_skipped,
        },
        left_out_bouts: LeftOutBouts {
            implausible_excursion: a.estimator.implausible_excursion_bouts,
            too_few_steps: a.estimator.short_bouts,
            unsteady_posture: a.estimator.unsteady_posture_bouts,
        },
        parameters: Parameters {
            // A map orders its keys: the file lists the parameters alphabetically.
            detector: serde_json::to_value(config.detector).unwrap_or_default(),
            leg_length_m: config.parameters.leg_length_m,
            orientation: config.orientation.algorithm.name().to_owned(),
            step_length_exponent: config.parameters.step_length_exponent,
            step_length_factor: config.parameters.step_length_factor,
        },
        software: Software {
            name: "gait-lab".to_owned(),
            version: env!("CARGO_PKG_VERSION").to_owned(),
        },
        steps: a
            .steps
            .iter()
            .filter(|s| bouts.contains(&s.bout))
            .map(|s| StepRecord {
                bout: s.bout,
                duration_s: s.duration_s,
                end_s: s.end_s,
                heading_change_deg: finite(s.heading_change_deg),
                in_turn: !a.turns_overlapping(s.start_s, s.end_s, false).is_empty(),
                length_m: finite(s.length_m),
                pelvis_excursion_m: finite(s.excursion_m),
                side: s.side,
                start_s: s.start_s,
            })
            .collect(),
        strides: a
            .strides
            .iter()
            .filter(|s| bouts.contains(&s.bout))
            .map(|s| StrideRecord {
                bout: s.bout,
                double_support_s: optional(s.double_support_s),
                duration_s: s.duration_s,
                end_s: s.end_s,
                length_m: finite(s.length_m),
                side: s.side,
                speed_mps: finite(s.speed_mps),
                stance_s: optional(s.stance_s),
                start_s: s.start_s,
                swing_s: optional(s.swing_s),
            })
            .collect(),
        summary: SummaryRecord {
            cadence_steps_per_min: finite(s.cadence),
            n_bouts: a.bouts.len(),
            n_steady_steps: s.steps,
            n_steady_strides: s.strides,
            n_steps: reported_steps(a),
            n_turns: a.turns.len(),
            side_confidence_high_percent: finite(sure),
            side_confidence_low_percent: finite(unsure),
            side_pendulum_z: finite(a.side_sign.pendulum_z),
            side_sign_certainty: finite(a.side_sign.right_certainty),
            side_yaw_rule_agreement_percent: a
                .side_sign
                .yaw_rule_agreement
                .and_then(|v| finite(100.0 * v)),
            sides_against_yaw_rule: a.side_sign.against_yaw_rule,
            stance_percent: finite(s.stance_percent),
            step_length_m: finite(s.step_length),
            step_time_cv_percent: finite(s.step_time_cv),
            step_time_s: finite(s.step_time),
            stride_length_m: finite(s.stride_length),
            stride_time_s: finite(s.stride_time),
            swing_percent: finite(100.0 - s.stance_percent),
            walking_speed_mps: finite(s.speed),
            walking_time_s: s.walking_s,
        },
        time_origin_s: a.time_origin_s,
        turns: a
            .turns
            .iter()
            .map(|t| TurnRecord {
                angle_deg: t.angle_deg,
                end_s: t.end_s,
                index: t.index,
                peak_rate_dps: t.peak_rate_dps,
                start_s: t.start_s,
            })
            .collect(),
    }
}

/// Writes the analysis's file (pretty-printed JSON).
pub fn write_json(
    a: &Analysis,
    input: &Path,
    config: &AnalysisConfig,
    out: &mut dyn std::io::Write,
) -> anyhow::Result<()> {
    serde_json::to_writer_pretty(out, &analysis_file(a, input, config))?;
    Ok(())
}

/// The session's steps, strides, bouts and turns as [`gait_parameters::session`] reads them.
pub fn session(a: &Analysis) -> Session<'_> {
    Session {
        steps: &a.steps,
        strides: &a.strides,
        bouts: &a.bouts,
        turns: a.turns.len(),
    }
}

pub fn summary(a: &Analysis) -> Summary {
    session(a).summary()
}

pub fn reported_steps(a: &Analysis) -> usize {
    session(a).reported_steps()
}

/// A side this sure (`side_confidence`) matched INDIP's on 97 % of mobgap-lab's contacts…
pub const SURE_SIDE: f64 = 0.95;
/// …and one less sure than this on 83 %: worth a look before trusting a left/right difference.
pub const UNSURE_SIDE: f64 = 0.9;

/// How sure the sides of the reported bouts' initial contacts are: their number and the
/// percentages at least [`SURE_SIDE`] and below [`UNSURE_SIDE`] (`unknown` counts as unsure).
pub fn side_certainty(a: &Analysis) -> (usize, f64, f64) {
    let bouts: BTreeSet<u64> = a.bouts.iter().map(|b| b.index).collect();
    let confidences: Vec<f64> = a
        .events
        .iter()
        .filter(|e| e.kind == EventKind::InitialContact && bouts.contains(&e.bout))
        .map(|e| e.side_confidence)
        .collect();
    let n = confidences.len();
    let percent = |keep: &dyn Fn(f64) -> bool| {
        100.0 * confidences.iter().filter(|&&c| keep(c)).count() as f64 / n as f64
    };
    (
        n,
        percent(&|c| c >= SURE_SIDE),
        percent(&|c| c < UNSURE_SIDE),
    )
}

/// The thesis's table 4.3 in words.
pub fn table(a: &Analysis) -> String {
    session(a).table()
}

pub fn run(args: &AnalyzeArgs) -> anyhow::Result<String> {
    let config = config(&args.options)?;
    let single = match args.inputs.as_slice() {
        [one] if !one.is_dir() && args.out.is_none() => one,
        _ => {
            if args.known_distance.is_some() {
                bail!("--known-distance fits one walk: give that one input");
            }
            if args.json.is_some() || args.csv.is_some() {
                bail!("with several inputs or a folder, write the results with --out DIR");
            }
            let out = args
                .out
                .as_ref()
                .context("with several inputs or a folder, say where the results go: --out DIR")?;
            return crate::cohort::run(args, &config, out);
        }
    };
    if args.csv.as_deref().is_some_and(gait_io::is_stdio) {
        bail!(
            "--csv writes six tables into a folder; give the folder (or --json - for standard output)"
        );
    }
    // The folder itself too: `--csv INPUT.csv` names a folder that cannot be made.
    let outputs = args
        .json
        .iter()
        .cloned()
        .chain(args.csv.iter().flat_map(|dir| {
            std::iter::once(dir.clone()).chain(TABLES.iter().map(move |name| dir.join(name)))
        }));
    for output in outputs {
        refuse_overwriting_inputs(&output, &args.options.filter.inputs(single))?;
    }
    let options = &args.options;
    let mut config = config;
    let mut analysis = analyze_file(single, &options.read_options(), &config)?;
    let mut fitted_note = String::new();
    if let Some(known) = args.known_distance {
        let population = config.parameters.step_length_factor;
        let fitted = fitted_step_factor(&analysis, population, known)?;
        config.parameters.step_length_factor = fitted;
        // Again with the fitted factor: lengths are proportional to it, the bout gates on them not.
        analysis = analyze_file(single, &options.read_options(), &config)?;
        let walked = walked_m(&analysis);
        fitted_note = format!(
            "step-length factor fitted to the known {known} m: {fitted:.3} (population {population}); the steps now add up to {walked:.2} m. Use --step-factor {fitted:.3} for this person's other walks\n"
        );
    }
    if let Some(path) = &args.json {
        gait_io::write_output(path, |out| write_json(&analysis, single, &config, out))?;
    }
    if let Some(dir) = &args.csv {
        write_tables(&analysis, &config, dir)?;
    }
    let mut out = table(&analysis);
    out.push_str(&analysis.input_skipped_text);
    if !fitted_note.is_empty() {
        out.push_str(&fitted_note);
    } else if args.options.step_factor == EstimatorParams::default().step_length_factor
        && !analysis.steps.is_empty()
    {
        out.push_str(UNCERTAIN_LENGTHS);
        out.push('\n');
    }
    let c = analysis.detector;
    if c.interpolated_samples > 0 || c.long_gaps > 0 {
        out.push_str(&format!(
            "gaps in the time stamps: {} missing samples filled by interpolation (gaps up to {} s), {} longer gap(s) cut the analysis\n",
            c.interpolated_samples, config.detector.max_gap_s, c.long_gaps
        ));
    }
    let e = analysis.estimator;
    if e.unsteady_posture_bouts > 0 || e.implausible_excursion_bouts > 0 {
        out.push_str(&format!(
            "not walking, left out: {} bout(s) in which the sensor kept tilting (handled, not worn), {} in which the pelvis rose more than a walking step can\n",
            e.unsteady_posture_bouts, e.implausible_excursion_bouts
        ));
    }
    let (contacts, sure, unsure) = side_certainty(&analysis);
    if contacts > 0 {
        out.push_str(&format!(
            "sides: {sure:.0} % of the {contacts} initial contacts sure (side confidence ≥ {SURE_SIDE}), {unsure:.0} % unsure (< {UNSURE_SIDE}: check them before reading a left/right difference)\n"
        ));
        if !analysis.body_axes {
            out.push_str(SIDES_WITHOUT_AXES);
            out.push('\n');
        }
        let sign = analysis.side_sign;
        if sign.against_yaw_rule {
            let against = if analysis.body_axes {
                "the axes given put"
            } else {
                "the pelvis's yaw rate (McCamley's rule, which not every pelvis follows) puts"
            };
            out.push_str(&format!(
                "sides: the walk's forward (the inverted pendulum's, {:.1} standard errors) puts the right where {against} the left: the sides follow the walk, {:.0} % sure\n",
                -sign.pendulum_z,
                100.0 * sign.right_certainty
            ));
        }
    }
    // The pelvis angles are body angles only when the axes are known.
    if args.options.axes.is_some() {
        out.push_str(&pelvis_ranges(&analysis));
    }
    Ok(out)
}

/// Range of motion of the mean pelvis curves of each foot's gait cycle, from the bout with the
/// most cycles of that foot.
pub fn pelvis_ranges(a: &Analysis) -> String {
    use gait_events::Side;
    let mut s = String::new();
    for angle in ["obliquity", "tilt", "rotation"] {
        let range = |side: Side| {
            a.bouts
                .iter()
                .flat_map(|b| b.pelvis.iter())
                .filter(|c| c.angle == angle && c.side == side && c.cycles > 0)
                .max_by_key(|c| c.cycles)
                .and_then(|c| {
                    let finite = c.mean_deg.iter().copied().filter(|v| v.is_finite());
                    let lo = finite.clone().fold(f64::INFINITY, f64::min);
                    let hi = finite.fold(f64::NEG_INFINITY, f64::max);
                    (hi >= lo).then(|| format!("{:.1} ({} cycles)", hi - lo, c.cycles))
                })
                .unwrap_or_else(|| "—".to_owned())
        };
        s.push_str(&format!(
            "{:<28} {:>18} {:>18}\n",
            format!("pelvic {angle} range (°)"),
            range(Side::Left),
            range(Side::Right)
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `gait analyze`'s own options parsed from a command line.
    fn parsed(args: &[&str]) -> AnalyzeArgs {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Command {
            #[command(flatten)]
            analyze: AnalyzeArgs,
        }
        Command::parse_from(std::iter::once("gait-analyze").chain(args.iter().copied())).analyze
    }

    /// The reading on a thread of its own (one file: two cores) gives the analysis of the reading
    /// in line, to the bit: the same JSON document, trace and count.
    #[test]
    fn the_reading_on_its_own_thread_gives_the_same_analysis() {
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        for args in [
            vec!["recordings/lab-walk.mcap", "--leg-length", "0.964"],
            vec![
                "recordings/lab-walk.imu.csv",
                "--axes",
                "x=up,y=right,z=forward",
                "--leg-length",
                "0.964",
            ],
        ] {
            let args = parsed(&args);
            let config = config(&args.options).unwrap();
            let input = repo.join(&args.inputs[0]);
            let document = |reader_thread: bool| {
                let run = Run {
                    reader_thread,
                    trace: true,
                    ..Run::default()
                };
                let a =
                    analyze_file_with(&input, &args.options.read_options(), &config, run).unwrap();
                assert!(a.events.len() > 20, "{} events", a.events.len());
                (
                    serde_json::to_string(&analysis_file(&a, &input, &config)).unwrap(),
                    a.trace,
                    a.samples,
                )
            };
            assert!(document(true) == document(false), "{}", input.display());
        }
    }
}
