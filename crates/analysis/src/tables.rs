//! `gait analyze --csv DIR`: the analysis's tables, one CSV per table of the JSON, rounded to
//! what the sensor resolves.
use std::path::Path;

use anyhow::Context;
use gait_io::write_atomically;

use gait_events::Side;

use crate::analyze::{analysis_file, side};
use crate::pipeline::{Analysis, AnalysisConfig};

fn write_csv(path: &Path, header: &[&str], rows: Vec<Vec<String>>) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    for r in rows {
        w.write_record(&r)?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?;
    write_atomically(path, &bytes)
}

/// Writes the analysis's tables into `dir`: every table of the JSON (events, steps, strides,
/// bouts with every field, turns) and the pelvis curves, one row per record, the bout's key
/// `bout` in each; a run of contacts that made no bout is a row of `bouts.csv` with its reason
/// in `status`. Values are rounded to what the sensor resolves: 1 ms, 1 mm, 0.01°.
pub fn write_tables(a: &Analysis, config: &AnalysisConfig, dir: &Path) -> anyhow::Result<()> {
    use gait_model::formats::analysis::{EventType, Maybe, StatRecord};
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // The file's records: the same fields as the JSON.
    let file = analysis_file(a, Path::new(""), config);
    let n = |v: Maybe, decimals: usize| v.map_or(String::new(), |x| format!("{x:.decimals$}"));
    let t = |v: f64| format!("{v:.3}");
    let side = |s: Side| side(s).to_owned();
    write_csv(
        &dir.join(TABLES[0]),
        &["bout", "t_s", "type", "side", "side_confidence"],
        file.events
            .iter()
            .map(|e| {
                vec![
                    e.bout.to_string(),
                    t(e.t_s),
                    match e.kind {
                        EventType::InitialContact => "initial_contact",
                        EventType::FinalContact => "final_contact",
                    }
                    .to_owned(),
                    side(e.side),
                    n(e.side_confidence, 3),
                ]
            })
            .collect(),
    )?;
    write_csv(
        &dir.join(TABLES[1]),
        &[
            "bout",
            "start_s",
            "end_s",
            "side",
            "duration_s",
            "length_m",
            "pelvis_excursion_m",
            "heading_change_deg",
            "in_turn",
        ],
        file.steps
            .iter()
            .map(|s| {
                vec![
                    s.bout.to_string(),
                    t(s.start_s),
                    t(s.end_s),
                    side(s.side),
                    t(s.duration_s),
                    n(s.length_m, 3),
                    n(s.pelvis_excursion_m, 4),
                    n(s.heading_change_deg, 2),
                    s.in_turn.to_string(),
                ]
            })
            .collect(),
    )?;
    write_csv(
        &dir.join(TABLES[2]),
        &[
            "bout",
            "start_s",
            "end_s",
            "side",
            "length_m",
            "duration_s",
            "speed_mps",
            "stance_s",
            "swing_s",
            "double_support_s",
        ],
        file.strides
            .iter()
            .map(|s| {
                vec![
                    s.bout.to_string(),
                    t(s.start_s),
                    t(s.end_s),
                    side(s.side),
                    n(s.length_m, 3),
                    t(s.duration_s),
                    n(s.speed_mps, 3),
                    n(s.stance_s, 3),
                    n(s.swing_s, 3),
                    n(s.double_support_s, 3),
                ]
            })
            .collect(),
    )?;
    let stat_names = [
        "step_length_m",
        "step_time_s",
        "stride_time_s",
        "stance_s",
        "swing_s",
        "stance_percent",
        "double_support_s",
    ];
    let mut header: Vec<String> = [
        "bout",
        "status",
        "start_s",
        "end_s",
        "n_steps",
        "n_strides",
        "cadence_steps_per_min",
        "walking_speed_mps",
        "stride_length_m",
        "stride_length_sd_m",
        "step_time_cv_percent",
        "step_time_asymmetry_percent",
        "step_length_asymmetry_percent",
        "turns",
    ]
    .map(str::to_owned)
    .to_vec();
    for name in stat_names {
        for part in ["mean", "sd", "n"] {
            header.push(format!("{name}_{part}"));
        }
    }
    let stat =
        |s: &StatRecord, decimals: usize| [n(s.mean, decimals), n(s.sd, decimals), s.n.to_string()];
    let mut rows: Vec<(u64, Vec<String>)> = file
        .bouts
        .iter()
        .map(|b| {
            let mut row = vec![
                b.index.to_string(),
                "walking".to_owned(),
                t(b.start_s),
                t(b.end_s),
                b.n_steps.to_string(),
                b.n_strides.to_string(),
                n(b.cadence_steps_per_min, 2),
                n(b.walking_speed_mps, 3),
                n(b.stride_length_m, 3),
                n(b.stride_length_sd_m, 3),
                n(b.step_time_cv_percent, 2),
                n(b.step_time_asymmetry_percent, 2),
                n(b.step_length_asymmetry_percent, 2),
                b.turns.to_string(),
            ];
            for (s, decimals) in [
                (&b.step_length_m, 3),
                (&b.step_time_s, 3),
                (&b.stride_time_s, 3),
                (&b.stance_s, 3),
                (&b.swing_s, 3),
                (&b.stance_percent, 2),
                (&b.double_support_s, 3),
            ] {
                row.extend(stat(s, decimals));
            }
            (b.index, row)
        })
        .collect();
    // The runs of contacts that made no bout, in their place: no bout index is missing unsaid.
    for l in &a.left_out {
        let mut row = vec![
            l.index.to_string(),
            format!("left out: {}", left_out_reason(l.reason)),
            t(l.start_s),
            t(l.end_s),
            l.n_steps.to_string(),
        ];
        row.resize(header.len(), String::new());
        rows.push((l.index, row));
    }
    rows.sort_by_key(|(index, _)| *index);
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    write_csv(
        &dir.join(TABLES[3]),
        &header,
        rows.into_iter().map(|(_, r)| r).collect(),
    )?;
    write_csv(
        &dir.join(TABLES[4]),
        &["turn", "start_s", "end_s", "angle_deg", "peak_rate_dps"],
        file.turns
            .iter()
            .map(|u| {
                vec![
                    u.index.to_string(),
                    t(u.start_s),
                    t(u.end_s),
                    format!("{:.2}", u.angle_deg),
                    format!("{:.2}", u.peak_rate_dps),
                ]
            })
            .collect(),
    )?;
    let mut curves = Vec::new();
    for b in &file.bouts {
        for c in &b.pelvis_cycle {
            for (percent, (mean, sd)) in c.mean_deg.iter().zip(&c.sd_deg).enumerate() {
                curves.push(vec![
                    b.index.to_string(),
                    c.angle.clone(),
                    side(c.side),
                    c.cycles.to_string(),
                    percent.to_string(),
                    n(*mean, 2),
                    n(*sd, 2),
                ]);
            }
        }
    }
    write_csv(
        &dir.join(TABLES[5]),
        &[
            "bout", "angle", "side", "cycles", "percent", "mean_deg", "sd_deg",
        ],
        curves,
    )?;
    Ok(())
}

/// A left-out bout's reason in words.
pub fn left_out_reason(reason: gait_model::LeftOutReason) -> &'static str {
    match reason {
        gait_model::LeftOutReason::TooFewSteps => "too few steps",
        gait_model::LeftOutReason::UnsteadyPosture => "the sensor kept tilting (handled, not worn)",
        gait_model::LeftOutReason::ImplausibleExcursion => {
            "the pelvis rose more than a walking step can"
        }
    }
}

/// The tables `--csv DIR` writes.
pub const TABLES: [&str; 6] = [
    "events.csv",
    "steps.csv",
    "strides.csv",
    "bouts.csv",
    "turns.csv",
    "pelvis_cycles.csv",
];
