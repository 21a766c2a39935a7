//! `gait analyze` of many inputs at once (a folder, a cohort): one analysis per core, each
//! input's JSON (and CSV tables) written as soon as it is done, and one table of every session
//! (`sessions.csv`). Memory holds one analysis per core, whatever the number of inputs. A bad
//! input is reported and skipped; the others are written.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, bail};
use gait_model::formats::analysis::{Maybe, SummaryRecord};
use rayon::prelude::*;

use crate::analyze::{AnalyzeArgs, Run, analysis_file, analyze_file_with, write_tables};
use crate::pipeline::AnalysisConfig;

/// The name of the summary table in the output folder.
pub const SESSIONS: &str = "sessions.csv";

/// Every recording and IMU CSV the inputs name (a folder: the files in it, not below it), in
/// order, each once.
pub fn expand(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .with_context(|| format!("cannot read {}", input.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file() && is_input(p))
                .collect();
            found.sort();
            if found.is_empty() {
                bail!(
                    "{}: no recording (.mcap) or IMU CSV (.imu.csv) in it",
                    input.display()
                );
            }
            files.extend(found);
        } else {
            files.push(input.clone());
        }
    }
    let mut seen = std::collections::HashSet::new();
    files.retain(|f| seen.insert(std::fs::canonicalize(f).unwrap_or_else(|_| f.clone())));
    Ok(files)
}

fn is_input(p: &Path) -> bool {
    let name = p.to_string_lossy();
    name.ends_with(".mcap") || name.ends_with(".imu.csv")
}

/// An output name for each input: its file name without `.mcap` / `.imu.csv` / `.csv`, made
/// unique with `-2`, `-3`, … where two inputs share one.
pub fn names(files: &[PathBuf]) -> Vec<String> {
    let mut used: BTreeMap<String, usize> = BTreeMap::new();
    files
        .iter()
        .map(|f| {
            let name = f
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "input".into());
            let stem = ["imu.csv", "mcap", "csv"]
                .iter()
                .find_map(|ext| name.strip_suffix(&format!(".{ext}")))
                .unwrap_or(&name)
                .to_owned();
            let n = used.entry(stem.clone()).or_insert(0);
            *n += 1;
            if *n == 1 { stem } else { format!("{stem}-{n}") }
        })
        .collect()
}

/// One row of `sessions.csv`.
struct Row {
    input: String,
    name: String,
    result: Result<(f64, SummaryRecord), String>,
}

/// Runs the analysis of every input; returns the printed summary. Fails (after writing the
/// others) when an input could not be analysed.
pub fn run(args: &AnalyzeArgs, config: &AnalysisConfig, out: &Path) -> anyhow::Result<String> {
    let files = expand(&args.inputs)?;
    let names = names(&files);
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let every_input: Vec<&Path> = files
        .iter()
        .map(PathBuf::as_path)
        .chain(args.options.filter.noise_model.as_deref())
        .collect();
    for name in &names {
        gait_io::refuse_overwriting_inputs(&out.join(format!("{name}.json")), &every_input)?;
    }
    gait_io::refuse_overwriting_inputs(&out.join(SESSIONS), &every_input)?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        indicatif::ProgressBar::new(files.len() as u64).with_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} inputs ({per_sec}, {eta} left) {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        )
    } else {
        indicatif::ProgressBar::hidden()
    };
    let failures = Mutex::new(Vec::new());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .context("cannot start the worker threads")?;
    let rows: Vec<Row> = pool.install(|| {
        files
            .par_iter()
            .zip(names.par_iter())
            .map(|(file, name)| {
                let result = one(args, config, file, name, out);
                if let Err(e) = &result {
                    bar.suspend(|| eprintln!("skipped {}: {e:#}", file.display()));
                    if let Ok(mut f) = failures.lock() {
                        f.push(file.clone());
                    }
                }
                bar.inc(1);
                Row {
                    input: file.display().to_string(),
                    name: name.clone(),
                    result: result.map_err(|e| format!("{e:#}")),
                }
            })
            .collect()
    });
    bar.finish_and_clear();
    write_sessions(&out.join(SESSIONS), &rows)?;
    let failed = failures.into_inner().unwrap_or_default();
    let ok = rows.len() - failed.len();
    let hours: f64 = rows
        .iter()
        .filter_map(|r| r.result.as_ref().ok())
        .map(|(d, _)| d / 3600.0)
        .sum();
    let text = format!(
        "{ok} of {} inputs analysed ({hours:.2} recording-hours) -> {}/NAME.json and {}\n",
        rows.len(),
        out.display(),
        out.join(SESSIONS).display()
    );
    if !failed.is_empty() {
        // The failure is the exit code whether or not anyone still reads standard output.
        let _ = gait_io::print(&text);
        bail!(
            "{} of {} inputs could not be analysed (their rows in {} say why)",
            failed.len(),
            rows.len(),
            out.join(SESSIONS).display()
        );
    }
    Ok(text)
}

/// One input: analysed on this thread, its files written, its summary kept.
fn one(
    args: &AnalyzeArgs,
    config: &AnalysisConfig,
    file: &Path,
    name: &str,
    out: &Path,
) -> anyhow::Result<(f64, SummaryRecord)> {
    let options = &args.options;
    let analysis = analyze_file_with(file, &options.read_options(), config, Run::default())?;
    let document = analysis_file(&analysis, file, config);
    gait_io::write_atomically_with(&out.join(format!("{name}.json")), |w| {
        Ok(serde_json::to_writer_pretty(w, &document)?)
    })?;
    if args.tables {
        write_tables(&analysis, config, &out.join(name))?;
    }
    Ok((analysis.duration_s, document.summary))
}

fn write_sessions(path: &Path, rows: &[Row]) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "input",
        "name",
        "status",
        "error",
        "duration_s",
        "n_bouts",
        "n_steps",
        "walking_time_s",
        "cadence_steps_per_min",
        "walking_speed_mps",
        "stride_length_m",
        "step_length_m",
        "step_time_s",
        "stride_time_s",
        "stance_percent",
        "swing_percent",
        "step_time_cv_percent",
        "n_turns",
        "side_confidence_high_percent",
        "side_confidence_low_percent",
        "side_pendulum_z",
        "sides_against_yaw_rule",
    ])?;
    let f = |v: Maybe| v.map_or(String::new(), |x| format!("{x:.4}"));
    for r in rows {
        let mut record = vec![r.input.clone(), r.name.clone()];
        match &r.result {
            Err(e) => {
                record.extend(["error".to_owned(), e.clone()]);
                record.extend(std::iter::repeat_n(String::new(), 18));
            }
            Ok((duration, s)) => {
                record.extend([
                    "ok".to_owned(),
                    String::new(),
                    format!("{duration:.2}"),
                    s.n_bouts.to_string(),
                    s.n_steps.to_string(),
                    format!("{:.2}", s.walking_time_s),
                    f(s.cadence_steps_per_min),
                    f(s.walking_speed_mps),
                    f(s.stride_length_m),
                    f(s.step_length_m),
                    f(s.step_time_s),
                    f(s.stride_time_s),
                    f(s.stance_percent),
                    f(s.swing_percent),
                    f(s.step_time_cv_percent),
                    s.n_turns.to_string(),
                    f(s.side_confidence_high_percent),
                    f(s.side_confidence_low_percent),
                    f(s.side_pendulum_z),
                    s.sides_against_yaw_rule.to_string(),
                ]);
            }
        }
        w.write_record(&record)?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?;
    gait_io::write_atomically(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_carry_no_folder() {
        let files: Vec<PathBuf> = ["a/s01.mcap", "b/s01.mcap", "c/s02.imu.csv", "s01.csv"]
            .iter()
            .map(PathBuf::from)
            .collect();
        assert_eq!(names(&files), ["s01", "s01-2", "s02", "s01-3"]);
    }
}
