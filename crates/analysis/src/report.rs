//! `gait report`: one self-contained HTML file (inline CSS and SVG, no script, no network) with
//! the session summary against normative ranges, the plots a clinician reads (vertical
//! acceleration with the contacts, pelvis angles over the gait cycle, step length and time per
//! step, left vs right) and the per-step table.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use plotters::prelude::*;
use serde_json::Value;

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
    key: &'static str,
    label: &'static str,
    unit: &'static str,
    low: f64,
    high: f64,
    source: &'static str,
}

const NORMS: &[Norm] = &[
    Norm {
        key: "walking_speed_mps",
        label: "Walking speed",
        unit: "m/s",
        low: 1.0,
        high: 1.4,
        source: "comfortable speed of healthy adults aged 20–79: 1.0–1.4 m/s by decade (Bohannon & Williams Andrews 2011, Physiotherapy 97:182)",
    },
    Norm {
        key: "cadence_steps_per_min",
        label: "Cadence",
        unit: "steps/min",
        low: 100.0,
        high: 125.0,
        source: "adults, free walking: mean 113 steps/min (Perry & Burnfield 2010, Gait Analysis, 2nd ed.)",
    },
    Norm {
        key: "stride_length_m",
        label: "Stride length",
        unit: "m",
        low: 1.2,
        high: 1.6,
        source: "adults, free walking: mean 1.41 m (Perry & Burnfield 2010)",
    },
    Norm {
        key: "stride_time_s",
        label: "Stride time",
        unit: "s",
        low: 0.95,
        high: 1.2,
        source: "from cadence 100–125 steps/min (Perry & Burnfield 2010)",
    },
    Norm {
        key: "stance_percent",
        label: "Stance",
        unit: "% of cycle",
        low: 57.0,
        high: 63.0,
        source: "stance 60 %, swing 40 % of the gait cycle (Perry & Burnfield 2010)",
    },
    Norm {
        key: "swing_percent",
        label: "Swing",
        unit: "% of cycle",
        low: 37.0,
        high: 43.0,
        source: "(Perry & Burnfield 2010)",
    },
    Norm {
        key: "step_time_cv_percent",
        label: "Step-time variability (CV)",
        unit: "%",
        low: 0.0,
        high: 3.0,
        source: "stride-time CV of healthy adults 1–3 % (Hausdorff 2005, J NeuroEng Rehabil 2:19)",
    },
];

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn f(v: &Value, k: &str) -> Option<f64> {
    v.get(k).and_then(|x| x.as_f64()).filter(|x| x.is_finite())
}

fn num(v: Option<f64>, p: usize) -> String {
    v.map_or("—".to_owned(), |x| format!("{x:.p$}"))
}

fn side_color(side: &str) -> RGBColor {
    match side {
        "left" => RGBColor(31, 119, 180),
        "right" => RGBColor(214, 39, 40),
        _ => RGBColor(120, 120, 120),
    }
}

/// The longest reported bout.
fn main_bout(a: &Value) -> Option<&Value> {
    a["bouts"].as_array()?.iter().max_by(|x, y| {
        let d = |b: &Value| f(b, "end_s").unwrap_or(0.0) - f(b, "start_s").unwrap_or(0.0);
        d(x).total_cmp(&d(y))
    })
}

fn svg(
    width: u32,
    height: u32,
    draw: impl FnOnce(DrawingArea<SVGBackend, plotters::coord::Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (width, height)).into_drawing_area();
        root.fill(&WHITE).context("plot")?;
        draw(root.clone())?;
        root.present().context("plot")?;
    }
    Ok(out)
}

fn acceleration_plot(a: &Value, trace: &[[f64; 2]]) -> anyhow::Result<Option<String>> {
    let Some(bout) = main_bout(a) else {
        return Ok(None);
    };
    let (t0, t1) = (
        f(bout, "start_s").unwrap_or(0.0) - 1.0,
        f(bout, "end_s").unwrap_or(0.0) + 1.0,
    );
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
    let events: Vec<(f64, String, String)> = a["events"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|e| {
            Some((
                f(e, "t_s")?,
                e["type"].as_str()?.to_owned(),
                e["side"].as_str().unwrap_or("").to_owned(),
            ))
        })
        .filter(|(t, _, _)| *t >= t0 && *t <= t1)
        .collect();
    svg(1000, 320, |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Vertical acceleration of the pelvis (gravity removed) with the detected contacts",
                ("sans-serif", 16),
            )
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
        for (t, kind, side) in &events {
            let y = value_at(*t);
            let c = side_color(side);
            if kind == "initial_contact" {
                chart
                    .draw_series(std::iter::once(TriangleMarker::new((*t, y), 6, c.filled())))
                    .context("plot")?;
            } else {
                chart
                    .draw_series(std::iter::once(Circle::new((*t, y), 4, c.stroke_width(2))))
                    .context("plot")?;
            }
        }
        Ok(())
    })
    .map(Some)
}

fn cycle_plot(bout: &Value) -> anyhow::Result<Option<String>> {
    let Some(curves) = bout["pelvis_cycle"].as_array() else {
        return Ok(None);
    };
    if curves
        .iter()
        .all(|c| c["cycles"].as_u64().unwrap_or(0) == 0)
    {
        return Ok(None);
    }
    struct Series {
        side: String,
        mean: Vec<f64>,
        sd: Vec<f64>,
        cycles: u64,
    }
    // One panel per angle, each foot's cycle in it (clinical colours: left red, right green).
    let mut panels_of: Vec<(String, Vec<Series>)> = Vec::new();
    for c in curves {
        let v = |k: &str| {
            c[k].as_array()
                .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
                .unwrap_or_default()
        };
        let series = Series {
            side: c["side"].as_str().unwrap_or("").to_owned(),
            mean: v("mean_deg"),
            sd: v("sd_deg"),
            cycles: c["cycles"].as_u64().unwrap_or(0),
        };
        let angle = c["angle"].as_str().unwrap_or("").to_owned();
        match panels_of.iter_mut().find(|(a, _)| *a == angle) {
            Some((_, list)) => list.push(series),
            None => panels_of.push((angle, vec![series])),
        }
    }
    let colour = |side: &str| match side {
        "left" => RGBColor(214, 39, 40),
        "right" => RGBColor(44, 160, 44),
        _ => RGBColor(31, 119, 180),
    };
    svg(1000, 300, |root| {
        let panels = root.split_evenly((1, panels_of.len().max(1)));
        for (panel, (name, list)) in panels.iter().zip(&panels_of) {
            let finite = |x: &f64| x.is_finite();
            let bounds = |f: &dyn Fn(f64, f64) -> f64| {
                list.iter()
                    .flat_map(|s| s.mean.iter().zip(&s.sd).map(|(m, d)| f(*m, *d)))
                    .filter(finite)
                    .collect::<Vec<f64>>()
            };
            let lo = bounds(&|m, d| m - d).into_iter().fold(f64::MAX, f64::min);
            let hi = bounds(&|m, d| m + d).into_iter().fold(f64::MIN, f64::max);
            if lo >= hi {
                continue;
            }
            let pad = 0.1 * (hi - lo) + 0.5;
            let counts: Vec<String> = list
                .iter()
                .map(|s| {
                    format!(
                        "{} {}",
                        s.side.chars().next().unwrap_or('?').to_uppercase(),
                        s.cycles
                    )
                })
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
            for s in list.iter().filter(|s| s.cycles > 0) {
                let (mean, sd) = (&s.mean, &s.sd);
                let band: Vec<(f64, f64)> = (0..mean.len())
                    .map(|i| (i as f64, mean[i] + sd[i]))
                    .chain((0..mean.len()).rev().map(|i| (i as f64, mean[i] - sd[i])))
                    .filter(|p| p.1.is_finite())
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        band,
                        colour(&s.side).mix(0.15).filled(),
                    )))
                    .context("plot")?;
                chart
                    .draw_series(LineSeries::new(
                        mean.iter()
                            .enumerate()
                            .filter(|(_, m)| m.is_finite())
                            .map(|(i, m)| (i as f64, *m)),
                        colour(&s.side).stroke_width(2),
                    ))
                    .context("plot")?;
            }
        }
        Ok(())
    })
    .map(Some)
}

fn per_step_plot(a: &Value) -> anyhow::Result<Option<String>> {
    let steps: Vec<(usize, f64, f64, String)> = a["steps"]
        .as_array()
        .into_iter()
        .flatten()
        .enumerate()
        .filter_map(|(i, s)| {
            Some((
                i + 1,
                f(s, "length_m")?,
                f(s, "duration_s")?,
                s["side"].as_str().unwrap_or("").to_owned(),
            ))
        })
        .collect();
    if steps.len() < 2 {
        return Ok(None);
    }
    let n = steps.len() as f64 + 1.0;
    svg(1000, 420, |root| {
        let (top, bottom) = root.split_vertically(210);
        for (area, title, unit, value) in [
            (&top, "Step length per step", "m", 1usize),
            (&bottom, "Step time per step", "s", 2usize),
        ] {
            let v = |s: &(usize, f64, f64, String)| if value == 1 { s.1 } else { s.2 };
            let (lo, hi) = steps
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), s| (l.min(v(s)), h.max(v(s))));
            let pad = 0.1 * (hi - lo).max(0.05);
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{title} (blue left, red right)"),
                    ("sans-serif", 15),
                )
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
                        .map(|s| Circle::new((s.0 as f64, v(s)), 4, side_color(&s.3).filled())),
                )
                .context("plot")?;
        }
        Ok(())
    })
    .map(Some)
}

fn left_right_plot(a: &Value) -> anyhow::Result<Option<String>> {
    let mean = |list: &str, key: &str, side: &str| {
        let v: Vec<f64> = a[list]
            .as_array()
            .into_iter()
            .flatten()
            .filter(|s| s["side"] == side)
            .filter_map(|s| f(s, key))
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let rows = [
        ("step length (m)", "steps", "length_m"),
        ("step time (s)", "steps", "duration_s"),
        ("stance (s)", "strides", "stance_s"),
        ("swing (s)", "strides", "swing_s"),
    ];
    let values: Vec<(&str, f64, f64)> = rows
        .iter()
        .filter_map(|(n, l, k)| Some((*n, mean(l, k, "left")?, mean(l, k, "right")?)))
        .collect();
    if values.is_empty() {
        return Ok(None);
    }
    svg(1000, 260, |root| {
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
            for (i, (v, side)) in [(*l, "left"), (*r, "right")].iter().enumerate() {
                let x = i as f64;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x + 0.2, 0.0), (x + 0.8, *v)],
                        side_color(side).filled(),
                    )))
                    .context("plot")?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("{side} {v:.2}"),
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

/// The bouts left out as not walking (a JSON from before these counts has none).
fn left_out(counts: &Value) -> String {
    let n = |k: &str| counts[k].as_u64().unwrap_or(0);
    let (posture, excursion) = (n("unsteady_posture"), n("implausible_excursion"));
    if posture + excursion == 0 {
        return String::new();
    }
    format!(
        "<p>Not walking, left out: {posture} bout(s) in which the sensor kept tilting (handled, not worn), {excursion} in which the pelvis rose more than a walking step can.</p>"
    )
}

/// How sure the contacts' sides are (a report from before the summary carried it: nothing).
fn side_certainty(summary: &Value) -> String {
    let (Some(sure), Some(unsure)) = (
        summary["side_confidence_high_percent"].as_f64(),
        summary["side_confidence_low_percent"].as_f64(),
    ) else {
        return String::new();
    };
    format!(
        "<p>Sides: {sure:.0} % of the initial contacts sure (side confidence ≥ {}), {unsure:.0} % unsure (&lt; {}): check those before reading a left/right difference.</p>",
        crate::analyze::SURE_SIDE,
        crate::analyze::UNSURE_SIDE
    )
}

/// The report's HTML.
pub fn render(
    a: &Value,
    trace: Option<&[[f64; 2]]>,
    meta: &BTreeMap<String, String>,
) -> anyhow::Result<String> {
    let mut h = String::new();
    let input = a["input"].as_str().unwrap_or("");
    let _ = write!(
        h,
        r#"<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>Gait report — {}</title>
<style>body{{font-family:system-ui,sans-serif;margin:24px auto;max-width:1040px;color:#222}}h1{{margin-bottom:0}}
.sub{{color:#666}}table{{border-collapse:collapse;margin:8px 0 16px}}td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right}}
th{{background:#f3f3f3}}td.l,th.l{{text-align:left}}.out{{background:#fde2e1}}.in{{background:#e3f4e1}}.src{{font-size:12px;color:#555}}
section{{margin-top:22px}}svg{{max-width:100%;height:auto}}</style></head><body>
<h1>Gait report</h1><p class="sub">{} · analysed {} · gait-lab {}</p>"#,
        esc(input),
        esc(input),
        chrono::Utc::now().format("%Y-%m-%d %H:%M UTC"),
        env!("CARGO_PKG_VERSION")
    );
    if !meta.is_empty() {
        h.push_str("<section><h2>Session</h2><table>");
        for (k, v) in meta {
            let _ = write!(
                h,
                r#"<tr><th class="l">{}</th><td class="l">{}</td></tr>"#,
                esc(k),
                esc(v)
            );
        }
        h.push_str("</table></section>");
    }
    let s = &a["summary"];
    let _ = write!(
        h,
        r#"<section><h2>Summary</h2><p>{} walking bout(s), {} steps, {} s of walking, {} turn(s). Figures over the {} steady-state strides (each bout's first and last step left out).</p>
{}<table><tr><th class="l">parameter</th><th>value</th><th>normative range</th><th class="l">source of the range</th></tr>"#,
        s["n_bouts"],
        s["n_steps"],
        num(f(s, "walking_time_s"), 1),
        s["n_turns"],
        s["n_steady_strides"],
        left_out(&a["left_out_bouts"]) + &side_certainty(s)
    );
    for n in NORMS {
        let v = f(s, n.key);
        let class = match v {
            Some(x) if x < n.low || x > n.high => "out",
            Some(_) => "in",
            None => "",
        };
        let p = if n.unit == "m/s" || n.unit == "m" || n.unit == "s" {
            2
        } else {
            1
        };
        let _ = write!(
            h,
            r#"<tr><td class="l">{} ({})</td><td class="{class}">{}</td><td>{}–{}</td><td class="l src">{}</td></tr>"#,
            n.label,
            n.unit,
            num(v, p),
            n.low,
            n.high,
            esc(n.source)
        );
    }
    h.push_str("</table><p class=\"src\">Green: within the range; red: outside. The ranges are for healthy adults and are a reference, not a diagnosis; they depend on age, height and the walking task.</p></section>");

    if let Some(svg) = trace
        .map(|t| acceleration_plot(a, t))
        .transpose()?
        .flatten()
    {
        let _ = write!(
            h,
            "<section><h2>Vertical acceleration and contacts</h2>{svg}<p class=\"src\">▲ initial contact, ○ final contact; blue = left, red = right. Longest walking bout (up to 20 s).</p></section>"
        );
    } else if trace.is_none() {
        h.push_str("<section><h2>Vertical acceleration and contacts</h2><p>Not available: the report was made from an analysis file; make it from the recording to see the signal.</p></section>");
    }
    if let Some(bout) = main_bout(a)
        && let Some(svg) = cycle_plot(bout)?
    {
        let _ = write!(
            h,
            "<section><h2>Pelvis angles over the gait cycle</h2>{svg}<p class=\"src\">Mean ± SD across the strides of the longest bout, from its second contact, each foot's cycles apart (left red, right green); 0 % and 100 % are initial contacts of that foot. Obliquity > 0: right side down; tilt > 0: anterior; rotation about the stride's own heading (the walk's turning removed), > 0 to the left. Needs the body axes (<code>--axes</code>).</p></section>"
        );
    }
    if let Some(svg) = per_step_plot(a)? {
        let _ = write!(
            h,
            "<section><h2>Step length and step time</h2>{svg}</section>"
        );
    }
    if let Some(svg) = left_right_plot(a)? {
        let _ = write!(h, "<section><h2>Left vs right</h2>{svg}</section>");
    }
    h.push_str(r#"<section><h2>Walking bouts</h2><table><tr><th>#</th><th>start (s)</th><th>end (s)</th><th>steps</th><th>cadence (steps/min)</th><th>speed (m/s)</th><th>stride length (m)</th><th>step-time CV (%)</th><th>turns</th></tr>"#);
    for b in a["bouts"].as_array().into_iter().flatten() {
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            b["index"],
            num(f(b, "start_s"), 2),
            num(f(b, "end_s"), 2),
            b["n_steps"],
            num(f(b, "cadence_steps_per_min"), 1),
            num(f(b, "walking_speed_mps"), 2),
            num(f(b, "stride_length_m"), 2),
            num(f(b, "step_time_cv_percent"), 1),
            b["turns"]
        );
    }
    h.push_str(r#"</table></section><section><h2>Steps</h2><table><tr><th>#</th><th>bout</th><th class="l">side</th><th>start (s)</th><th>end (s)</th><th>step time (s)</th><th>step length (m)</th><th class="l">turning</th></tr>"#);
    for (i, st) in a["steps"].as_array().into_iter().flatten().enumerate() {
        let _ = write!(
            h,
            r#"<tr><td>{}</td><td>{}</td><td class="l">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class="l">{}</td></tr>"#,
            i + 1,
            st["bout"],
            esc(st["side"].as_str().unwrap_or("")),
            num(f(st, "start_s"), 2),
            num(f(st, "end_s"), 2),
            num(f(st, "duration_s"), 3),
            num(f(st, "length_m"), 2),
            if st["in_turn"].as_bool() == Some(true) {
                "yes"
            } else {
                ""
            }
        );
    }
    let p = &a["parameters"];
    let _ = write!(
        h,
        r#"</table></section><section><h2>Method</h2><p class="src">Orientation {} (rest-bias estimation); contacts from the vertical acceleration (McCamley 2012, scaled to the cadence); side from the yaw rate; step length by the inverted pendulum (Zijlstra &amp; Hof 2003) with sensor height {} m and factor {}. Bout summaries leave out each bout's first and last step. Validation figures: the project's README.</p></section></body></html>"#,
        esc(p["orientation"].as_str().unwrap_or("")),
        p["leg_length_m"],
        p["step_length_factor"]
    );
    Ok(h)
}

/// Session metadata of a recording (opaque codes only: the recorder refuses identifying keys).
fn session_metadata(path: &Path) -> BTreeMap<String, String> {
    gait_io::Recording::open(path)
        .ok()
        .and_then(|r| r.metadata().ok())
        .and_then(|m| m.get("session").cloned())
        .unwrap_or_default()
}

pub fn run(args: &ReportArgs) -> anyhow::Result<String> {
    let input = &args.input;
    gait_io::refuse_overwriting_inputs(&args.output, &args.analyze.filter.inputs(input))?;
    let (json, trace, meta) = if input.extension().is_some_and(|e| e == "json") {
        let bytes =
            std::fs::read(input).with_context(|| format!("cannot read {}", input.display()))?;
        let file = gait_model::formats::AnalysisFile::from_slice(&bytes).with_context(|| {
            format!(
                "{} is not a gait-analysis/1 file (write one with `gait analyze --json`)",
                input.display()
            )
        })?;
        (serde_json::to_value(file)?, None, BTreeMap::new())
    } else {
        let config = config(&args.analyze)?;
        let run = crate::analyze::Run {
            trace: true,
            reader_thread: true,
            progress: true,
        };
        let analysis = analyze_file_with(
            input,
            args.analyze.axes.as_ref(),
            args.analyze.filter.fs,
            &config,
            run,
        )?;
        let meta = if input.extension().is_some_and(|e| e == "mcap") {
            session_metadata(input)
        } else {
            BTreeMap::new()
        };
        (
            serde_json::to_value(analysis_file(&analysis, input, &config))?,
            Some(analysis.trace),
            meta,
        )
    };
    let html = render(&json, trace.as_deref(), &meta)?;
    gait_io::write_atomically(&args.output, html.as_bytes())?;
    Ok(format!(
        "report: {} ({} KB)",
        args.output.display(),
        html.len() / 1024
    ))
}
