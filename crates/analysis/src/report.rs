//! `gait report`: one self-contained HTML file (inline CSS and SVG, no script, no network) with
//! the session summary against normative ranges (the verdict in words and in colour), the plots
//! a clinician reads (vertical acceleration with the contacts, pelvis angles over the gait
//! cycle, step length and time per step, left vs right; left blue, right red in every one) and
//! the tables; it prints on paper (repeated table headers, each chart with its heading).
//! Rendered from the typed `gait-analysis/1` file with maud.
//! One module at ~660 lines: the page is one template, and its charts share its scales and colours.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use gait_model::Side;
use gait_model::formats::AnalysisFile;
use gait_model::formats::analysis::{BoutRecord, EventType, Maybe};
use maud::{DOCTYPE, Markup, PreEscaped, html};
use plotters::prelude::*;

use crate::analyze::{AnalysisOptions, analysis_file, analyze_file_with, config};

#[derive(clap::Args, Debug, Clone)]
pub struct ReportArgs {
    /// A recording, an IMU CSV, or a `gait analyze --json` file
    pub input: PathBuf,
    /// Output HTML file
    #[arg(short, long)]
    pub output: PathBuf,
    /// Analysis options (for a recording or an IMU CSV)
    #[command(flatten)]
    pub analyze: AnalysisOptions,
}

/// A normative range and where it comes from.
struct Norm {
    value: fn(&gait_model::formats::analysis::SummaryRecord) -> Maybe,
    label: &'static str,
    unit: &'static str,
    low: f64,
    high: f64,
    source: &'static str,
}

const NORMS: &[Norm] = &[
    Norm {
        value: |s| s.walking_speed_mps,
        label: "Walking speed",
        unit: "m/s",
        low: 1.0,
        high: 1.4,
        source: "comfortable speed of healthy adults aged 20–79: 1.0–1.4 m/s by decade (Bohannon & Williams Andrews 2011, Physiotherapy 97:182)",
    },
    Norm {
        value: |s| s.cadence_steps_per_min,
        label: "Cadence",
        unit: "steps/min",
        low: 100.0,
        high: 125.0,
        source: "adults, free walking: mean 113 steps/min (Perry & Burnfield 2010, Gait Analysis, 2nd ed.)",
    },
    Norm {
        value: |s| s.stride_length_m,
        label: "Stride length",
        unit: "m",
        low: 1.2,
        high: 1.6,
        source: "adults, free walking: mean 1.41 m (Perry & Burnfield 2010)",
    },
    Norm {
        value: |s| s.stride_time_s,
        label: "Stride time",
        unit: "s",
        low: 0.95,
        high: 1.2,
        source: "from cadence 100–125 steps/min (Perry & Burnfield 2010)",
    },
    Norm {
        value: |s| s.stance_percent,
        label: "Stance",
        unit: "% of cycle",
        low: 57.0,
        high: 63.0,
        source: "stance 60 %, swing 40 % of the gait cycle (Perry & Burnfield 2010)",
    },
    Norm {
        value: |s| s.swing_percent,
        label: "Swing",
        unit: "% of cycle",
        low: 37.0,
        high: 43.0,
        source: "(Perry & Burnfield 2010)",
    },
    Norm {
        value: |s| s.step_time_cv_percent,
        label: "Step-time variability (CV)",
        unit: "%",
        low: 0.0,
        high: 3.0,
        source: "stride-time CV of healthy adults 1–3 % (Hausdorff 2005, J NeuroEng Rehabil 2:19)",
    },
];

/// One side's colour, the same in every chart: left blue, right red.
fn side_color(side: Side) -> RGBColor {
    match side {
        Side::Left => RGBColor(31, 119, 180),
        Side::Right => RGBColor(214, 39, 40),
        Side::Unknown => RGBColor(120, 120, 120),
    }
}

const SIDES_LEGEND: &str = "left blue, right red";

fn num(v: Maybe, p: usize) -> String {
    v.filter(|x| x.is_finite())
        .map_or("—".to_owned(), |x| format!("{x:.p$}"))
}

fn side_name(side: Side) -> &'static str {
    match side {
        Side::Left => "left",
        Side::Right => "right",
        Side::Unknown => "unknown",
    }
}

/// The longest reported bout.
fn main_bout(a: &AnalysisFile) -> Option<&BoutRecord> {
    a.bouts
        .iter()
        .max_by(|x, y| (x.end_s - x.start_s).total_cmp(&(y.end_s - y.start_s)))
}

/// An SVG chart drawn by plotters, titled for screen readers.
fn svg(
    width: u32,
    height: u32,
    title: &str,
    draw: impl FnOnce(DrawingArea<SVGBackend, plotters::coord::Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (width, height)).into_drawing_area();
        root.fill(&WHITE).context("plot")?;
        draw(root.clone())?;
        root.present().context("plot")?;
    }
    // The chart's title as its accessible name.
    let title = maud::html!(title { (title) }).into_string();
    let out = match out.find('>') {
        Some(i) => format!("{}{} role=\"img\">{title}{}", &out[..i], "", &out[i + 1..]),
        None => out,
    };
    Ok(out)
}

fn acceleration_plot(a: &AnalysisFile, trace: &[[f64; 2]]) -> anyhow::Result<Option<String>> {
    let Some(bout) = main_bout(a) else {
        return Ok(None);
    };
    let (t0, t1) = (bout.start_s - 1.0, bout.end_s + 1.0);
    let t1 = t1.min(t0 + 20.0);
    let pts: Vec<(f64, f64)> = trace
        .iter()
        .filter(|p| p[0] >= t0 && p[0] <= t1)
        .map(|p| (p[0], p[1]))
        .collect();
    if pts.len() < 10 {
        return Ok(None);
    }
    let (lo, hi) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p.1), h.max(p.1)));
    let value_at = |t: f64| {
        pts.iter()
            .min_by(|x, y| (x.0 - t).abs().total_cmp(&(y.0 - t).abs()))
            .map_or(0.0, |p| p.1)
    };
    let events: Vec<_> = a
        .events
        .iter()
        .filter(|e| e.t_s >= t0 && e.t_s <= t1)
        .collect();
    let title = "Vertical acceleration of the pelvis (gravity removed) with the detected contacts";
    svg(1000, 320, title, |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{title} ({SIDES_LEGEND})"), ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(t0..t1, (lo - 0.5)..(hi + 0.5))
            .context("plot")?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc("m/s²")
            .draw()
            .context("plot")?;
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), BLACK.stroke_width(1)))
            .context("plot")?;
        for e in &events {
            let y = value_at(e.t_s);
            let c = side_color(e.side);
            if e.kind == EventType::InitialContact {
                chart
                    .draw_series(std::iter::once(TriangleMarker::new(
                        (e.t_s, y),
                        6,
                        c.filled(),
                    )))
                    .context("plot")?;
            } else {
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (e.t_s, y),
                        4,
                        c.stroke_width(2),
                    )))
                    .context("plot")?;
            }
        }
        Ok(())
    })
    .map(Some)
}

fn cycle_plot(bout: &BoutRecord) -> anyhow::Result<Option<String>> {
    if bout.pelvis_cycle.iter().all(|c| c.cycles == 0) {
        return Ok(None);
    }
    // One panel per angle, each foot's cycles in it.
    let mut panels_of: Vec<(String, Vec<&gait_model::formats::analysis::CycleRecord>)> = Vec::new();
    for c in &bout.pelvis_cycle {
        match panels_of.iter_mut().find(|(a, _)| *a == c.angle) {
            Some((_, list)) => list.push(c),
            None => panels_of.push((c.angle.clone(), vec![c])),
        }
    }
    let nan = |v: &Maybe| v.unwrap_or(f64::NAN);
    let title = "Pelvis angles over the gait cycle of each foot, mean ± SD";
    svg(1000, 300, title, |root| {
        let panels = root.split_evenly((1, panels_of.len().max(1)));
        for (panel, (name, list)) in panels.iter().zip(&panels_of) {
            let values = |f: &dyn Fn(f64, f64) -> f64| {
                list.iter()
                    .flat_map(|c| {
                        c.mean_deg
                            .iter()
                            .zip(&c.sd_deg)
                            .map(|(m, d)| f(nan(m), nan(d)))
                    })
                    .filter(|x| x.is_finite())
                    .collect::<Vec<f64>>()
            };
            let lo = values(&|m, d| m - d).into_iter().fold(f64::MAX, f64::min);
            let hi = values(&|m, d| m + d).into_iter().fold(f64::MIN, f64::max);
            if lo >= hi {
                continue;
            }
            let pad = 0.1 * (hi - lo) + 0.5;
            let counts: Vec<String> = list
                .iter()
                .map(|c| format!("{} {}", side_name(c.side), c.cycles))
                .collect();
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!("{name} (cycles {})", counts.join(", ")),
                    ("sans-serif", 15),
                )
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(40)
                .build_cartesian_2d(0.0..100.0, (lo - pad)..(hi + pad))
                .context("plot")?;
            chart
                .configure_mesh()
                .x_desc("% gait cycle of each foot")
                .y_desc("deg")
                .draw()
                .context("plot")?;
            for c in list.iter().filter(|c| c.cycles > 0) {
                let mean: Vec<f64> = c.mean_deg.iter().map(nan).collect();
                let sd: Vec<f64> = c.sd_deg.iter().map(nan).collect();
                let band: Vec<(f64, f64)> = (0..mean.len())
                    .map(|i| (i as f64, mean[i] + sd[i]))
                    .chain((0..mean.len()).rev().map(|i| (i as f64, mean[i] - sd[i])))
                    .filter(|p| p.1.is_finite())
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        band,
                        side_color(c.side).mix(0.15).filled(),
                    )))
                    .context("plot")?;
                chart
                    .draw_series(LineSeries::new(
                        mean.iter()
                            .enumerate()
                            .filter(|(_, m)| m.is_finite())
                            .map(|(i, m)| (i as f64, *m)),
                        side_color(c.side).stroke_width(2),
                    ))
                    .context("plot")?;
            }
        }
        Ok(())
    })
    .map(Some)
}

fn per_step_plot(a: &AnalysisFile) -> anyhow::Result<Option<String>> {
    let steps: Vec<(usize, f64, f64, Side)> = a
        .steps
        .iter()
        .enumerate()
        .filter_map(|(i, s)| Some((i + 1, s.length_m?, s.duration_s, s.side)))
        .collect();
    if steps.len() < 2 {
        return Ok(None);
    }
    let n = steps.len() as f64 + 1.0;
    let title = "Step length and step time per step";
    svg(1000, 420, title, |root| {
        let (top, bottom) = root.split_vertically(210);
        for (area, title, unit, length) in [
            (&top, "Step length per step", "m", true),
            (&bottom, "Step time per step", "s", false),
        ] {
            let v = |s: &(usize, f64, f64, Side)| if length { s.1 } else { s.2 };
            let (lo, hi) = steps
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), s| (l.min(v(s)), h.max(v(s))));
            let pad = 0.1 * (hi - lo).max(0.05);
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{title} ({SIDES_LEGEND})"), ("sans-serif", 15))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .build_cartesian_2d(0.0..n, (lo - pad)..(hi + pad))
                .context("plot")?;
            chart
                .configure_mesh()
                .x_desc("step")
                .y_desc(unit)
                .draw()
                .context("plot")?;
            chart
                .draw_series(
                    steps
                        .iter()
                        .map(|s| Circle::new((s.0 as f64, v(s)), 4, side_color(s.3).filled())),
                )
                .context("plot")?;
        }
        Ok(())
    })
    .map(Some)
}

fn left_right_plot(a: &AnalysisFile) -> anyhow::Result<Option<String>> {
    fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
        let v: Vec<f64> = v.filter(|x| x.is_finite()).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }
    let by_side = |side: Side| {
        [
            mean(
                a.steps
                    .iter()
                    .filter(|s| s.side == side)
                    .filter_map(|s| s.length_m),
            ),
            mean(
                a.steps
                    .iter()
                    .filter(|s| s.side == side)
                    .map(|s| s.duration_s),
            ),
            mean(
                a.strides
                    .iter()
                    .filter(|s| s.side == side)
                    .filter_map(|s| s.stance_s),
            ),
            mean(
                a.strides
                    .iter()
                    .filter(|s| s.side == side)
                    .filter_map(|s| s.swing_s),
            ),
        ]
    };
    let (left, right) = (by_side(Side::Left), by_side(Side::Right));
    let names = [
        "step length (m)",
        "step time (s)",
        "stance (s)",
        "swing (s)",
    ];
    let values: Vec<(&str, f64, f64)> = names
        .iter()
        .zip(left.iter().zip(&right))
        .filter_map(|(n, (l, r))| Some((*n, (*l)?, (*r)?)))
        .collect();
    if values.is_empty() {
        return Ok(None);
    }
    let title = "Left against right: the means of each foot's steps and strides";
    svg(1000, 260, title, |root| {
        let panels = root.split_evenly((1, values.len()));
        for (panel, (name, l, r)) in panels.iter().zip(&values) {
            let hi = l.max(*r) * 1.25;
            let mut chart = ChartBuilder::on(panel)
                .caption(*name, ("sans-serif", 15))
                .margin(8)
                .x_label_area_size(25)
                .y_label_area_size(45)
                .build_cartesian_2d(0.0..2.0, 0.0..hi)
                .context("plot")?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(0)
                .draw()
                .context("plot")?;
            for (i, (v, side)) in [(*l, Side::Left), (*r, Side::Right)].iter().enumerate() {
                let x = i as f64;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x + 0.2, 0.0), (x + 0.8, *v)],
                        side_color(*side).filled(),
                    )))
                    .context("plot")?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("{} {v:.2}", side_name(*side)),
                        (x + 0.2, *v * 1.05),
                        ("sans-serif", 13),
                    )))
                    .context("plot")?;
            }
        }
        Ok(())
    })
    .map(Some)
}

/// Where a value stands against its range, in words (the colour repeats it on screen).
fn verdict(v: Maybe, n: &Norm) -> (&'static str, &'static str) {
    match v.filter(|x| x.is_finite()) {
        Some(x) if x < n.low => ("below the range", "out"),
        Some(x) if x > n.high => ("above the range", "out"),
        Some(_) => ("within the range", "in"),
        None => ("not measured", ""),
    }
}

const STYLE: &str = "body{font-family:system-ui,sans-serif;margin:24px auto;max-width:1040px;color:#222;padding:0 12px}\
h1{margin-bottom:0}.sub{color:#666}table{border-collapse:collapse;margin:8px 0 16px}\
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f3f3f3}td.l,th.l{text-align:left}\
.out{background:#fde2e1;font-weight:600}.in{background:#e3f4e1}.src{font-size:12px;color:#555}\
section{margin-top:22px}figure{margin:0}svg{max-width:100%;height:auto}\
@media print{body{margin:0;max-width:none}thead{display:table-header-group}tr,figure{break-inside:avoid}\
h2{break-after:avoid}section.chart{break-inside:avoid}.out,.in{background:none}a{color:inherit}}";

/// The report's HTML.
pub fn render(
    a: &AnalysisFile,
    trace: Option<&[[f64; 2]]>,
    meta: &BTreeMap<String, String>,
) -> anyhow::Result<String> {
    let input = a.input.clone().unwrap_or_default();
    let s = &a.summary;
    let acceleration = trace
        .map(|t| acceleration_plot(a, t))
        .transpose()?
        .flatten();
    let cycles = main_bout(a).map(cycle_plot).transpose()?.flatten();
    let per_step = per_step_plot(a)?;
    let left_right = left_right_plot(a)?;
    let lo = &a.left_out_bouts;
    let chart = |title: &str, svg: String, note: Markup| {
        html! {
            section.chart {
                h2 { (title) }
                figure { (PreEscaped(svg)) figcaption.src { (note) } }
            }
        }
    };
    let page = html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { "Gait report — " (input) }
                style { (PreEscaped(STYLE)) }
            }
            body {
                h1 { "Gait report" }
                p.sub {
                    (input) " · analysed " (chrono::Utc::now().format("%Y-%m-%d %H:%M UTC"))
                    " · " (a.software.name) " " (a.software.version)
                }
                @if !meta.is_empty() {
                    section {
                        h2 { "Session" }
                        table { tbody { @for (k, v) in meta { tr { th.l { (k) } td.l { (v) } } } } }
                    }
                }
                section {
                    h2 { "Summary" }
                    p {
                        (s.n_bouts) " walking bout(s), " (s.n_steps) " steps, "
                        (num(Some(s.walking_time_s), 1)) " s of walking, " (s.n_turns) " turn(s). Figures over the "
                        (s.n_steady_strides) " steady-state strides (each bout's first and last step left out)."
                    }
                    @if lo.unsteady_posture + lo.implausible_excursion > 0 {
                        p {
                            "Not walking, left out: " (lo.unsteady_posture)
                            " bout(s) in which the sensor kept tilting (handled, not worn), "
                            (lo.implausible_excursion) " in which the pelvis rose more than a walking step can."
                        }
                    }
                    @if let (Some(sure), Some(unsure)) = (s.side_confidence_high_percent, s.side_confidence_low_percent) {
                        p {
                            "Sides: " (format!("{sure:.0}")) " % of the initial contacts sure (side confidence ≥ "
                            (crate::analyze::SURE_SIDE) "), " (format!("{unsure:.0}")) " % unsure (< "
                            (crate::analyze::UNSURE_SIDE) "): check those before reading a left/right difference."
                        }
                    }
                    @if s.sides_against_yaw_rule {
                        p {
                            "Sides follow the walk's forward (the inverted pendulum's"
                            @if let Some(z) = s.side_pendulum_z { ", " (format!("{:.1}", -z)) " standard errors" }
                            ") against the pelvis's yaw rate (McCamley's rule) or the axes given: which way is right is less sure in this session."
                        }
                    }
                    table {
                        thead { tr { th.l { "parameter" } th { "value" } th.l { "against the range" } th { "normative range" } th.l { "source of the range" } } }
                        tbody {
                            @for n in NORMS {
                                @let v = (n.value)(s);
                                @let (words, class) = verdict(v, n);
                                @let p = if matches!(n.unit, "m/s" | "m" | "s") { 2 } else { 1 };
                                tr {
                                    td.l { (n.label) " (" (n.unit) ")" }
                                    td class=(class) { (num(v, p)) }
                                    td.l class=(class) { (words) }
                                    td { (n.low) "–" (n.high) }
                                    td.l.src { (n.source) }
                                }
                            }
                        }
                    }
                    p.src { "The verdict is in words (on screen the cell is also shaded: green within the range, pink outside). The ranges are for healthy adults and are a reference, not a diagnosis; they depend on age, height and the walking task." }
                }
                @if let Some(svg) = acceleration {
                    (chart("Vertical acceleration and contacts", svg, html! { "▲ initial contact, ○ final contact; " (SIDES_LEGEND) ". Longest walking bout (up to 20 s)." }))
                } @else if trace.is_none() {
                    section { h2 { "Vertical acceleration and contacts" } p { "Not available: the report was made from an analysis file; make it from the recording to see the signal." } }
                }
                @if let Some(svg) = cycles {
                    (chart("Pelvis angles over the gait cycle", svg, html! {
                        "Mean ± SD across the strides of the longest bout, from its second contact, each foot's cycles apart ("
                        (SIDES_LEGEND) "); 0 % and 100 % are initial contacts of that foot. Obliquity > 0: right side down; tilt > 0: anterior; rotation about the stride's own heading (the walk's turning removed), > 0 to the left. Needs the body axes ("
                        code { "--axes" } ")."
                    }))
                }
                @if let Some(svg) = per_step {
                    (chart("Step length and step time", svg, html! { (SIDES_LEGEND) "." }))
                }
                @if let Some(svg) = left_right {
                    (chart("Left vs right", svg, html! { (SIDES_LEGEND) "." }))
                }
                section {
                    h2 { "Walking bouts" }
                    table {
                        thead { tr { th { "#" } th { "start (s)" } th { "end (s)" } th { "steps" } th { "cadence (steps/min)" } th { "speed (m/s)" } th { "stride length (m)" } th { "step-time CV (%)" } th { "turns" } } }
                        tbody {
                            @for b in &a.bouts {
                                tr {
                                    td { (b.index) } td { (num(Some(b.start_s), 2)) } td { (num(Some(b.end_s), 2)) } td { (b.n_steps) }
                                    td { (num(b.cadence_steps_per_min, 1)) } td { (num(b.walking_speed_mps, 2)) }
                                    td { (num(b.stride_length_m, 2)) } td { (num(b.step_time_cv_percent, 1)) } td { (b.turns) }
                                }
                            }
                        }
                    }
                }
                section {
                    h2 { "Steps" }
                    table {
                        thead { tr { th { "#" } th { "bout" } th.l { "side" } th { "start (s)" } th { "end (s)" } th { "step time (s)" } th { "step length (m)" } th.l { "turning" } } }
                        tbody {
                            @for (i, st) in a.steps.iter().enumerate() {
                                tr {
                                    td { (i + 1) } td { (st.bout) } td.l { (side_name(st.side)) }
                                    td { (num(Some(st.start_s), 2)) } td { (num(Some(st.end_s), 2)) }
                                    td { (num(Some(st.duration_s), 3)) } td { (num(st.length_m, 2)) }
                                    td.l { @if st.in_turn { "yes" } }
                                }
                            }
                        }
                    }
                }
                section {
                    h2 { "Method" }
                    p.src {
                        "Orientation " (a.parameters.orientation) " (rest-bias estimation); contacts from the vertical acceleration (McCamley 2012, scaled to the cadence); side from the trunk's sway onto the landing foot (its direction from the axes, else from the yaw rate); step length by the inverted pendulum (Zijlstra & Hof 2003) with sensor height "
                        (a.parameters.leg_length_m) " m and factor " (a.parameters.step_length_factor)
                        ". Bout summaries leave out each bout's first and last step. Validation figures: the project's docs/gait-analysis.md."
                    }
                }
            }
        }
    };
    Ok(page.into_string())
}

/// Session metadata of a recording, of `unit`'s session in a lab's recording of several (opaque
/// codes only: the recorder refuses identifying keys).
fn session_metadata(path: &Path, unit: Option<&str>) -> BTreeMap<String, String> {
    gait_io::Recording::open(path)
        .ok()
        .and_then(|r| r.metadata().ok())
        .map(|m| gait_io::unit_session(&m, unit))
        .unwrap_or_default()
}

pub fn run(args: &ReportArgs) -> anyhow::Result<String> {
    let input = &args.input;
    gait_io::refuse_overwriting_inputs(&args.output, &args.analyze.filter.inputs(input))?;
    let (file, trace, meta) = if input.extension().is_some_and(|e| e == "json") {
        let bytes =
            std::fs::read(input).with_context(|| format!("cannot read {}", input.display()))?;
        let file = gait_model::formats::AnalysisFile::from_slice(&bytes).with_context(|| {
            format!(
                "{} is not a gait-analysis/1 file (write one with `gait analyze --json`)",
                input.display()
            )
        })?;
        (file, None, BTreeMap::new())
    } else {
        let config = config(&args.analyze)?;
        let run = crate::analyze::Run {
            trace: true,
            reader_thread: true,
            progress: true,
            early_contacts: false,
        };
        let analysis = analyze_file_with(input, &args.analyze.read_options(), &config, run)?;
        let meta = if input.extension().is_some_and(|e| e == "mcap") {
            session_metadata(input, args.analyze.device.as_deref())
        } else {
            BTreeMap::new()
        };
        let file = analysis_file(&analysis, input, &config);
        (file, Some(analysis.trace), meta)
    };
    let html = render(&file, trace.as_deref(), &meta)?;
    gait_io::write_output(&args.output, |w| Ok(w.write_all(html.as_bytes())?))?;
    Ok(format!(
        "report: {} ({} KB)",
        args.output.display(),
        html.len() / 1024
    ))
}
