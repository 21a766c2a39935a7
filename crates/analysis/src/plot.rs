//! The log-log Allan deviation plot (SVG, with plotters).
use std::path::Path;

use anyhow::Context;
use plotters::prelude::*;

use crate::noise::Series;
use gait_calibration::allan::AllanPoint;

pub fn allan_svg(path: &Path, series: &[Series], curves: &[Vec<AllanPoint>]) -> anyhow::Result<()> {
    let drawable = |c: &Vec<AllanPoint>| c.iter().any(|p| p.deviation > 0.0);
    let units: Vec<&str> = {
        let mut u: Vec<&str> = series
            .iter()
            .zip(curves)
            .filter(|(_, c)| drawable(c))
            .map(|(s, _)| s.unit)
            .collect();
        u.dedup();
        u
    };
    anyhow::ensure!(!units.is_empty(), "nothing to plot: every axis is constant");
    let root = SVGBackend::new(path, (900, 420 * units.len() as u32)).into_drawing_area();
    root.fill(&WHITE).context("plot")?;
    let panels = root.split_evenly((units.len(), 1));
    let colors = [RED, BLUE, GREEN, MAGENTA, CYAN, BLACK];
    for (panel, unit) in panels.iter().zip(&units) {
        let mine: Vec<(&Series, &Vec<AllanPoint>)> = series
            .iter()
            .zip(curves)
            .filter(|(s, _)| s.unit == *unit)
            .collect();
        let all = mine.iter().flat_map(|(_, c)| c.iter());
        let (mut t0, mut t1, mut d0, mut d1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in all.filter(|p| p.deviation > 0.0) {
            t0 = t0.min(p.tau_s);
            t1 = t1.max(p.tau_s);
            d0 = d0.min(p.deviation);
            d1 = d1.max(p.deviation);
        }
        if t0 >= t1 || d0 >= d1 {
            continue;
        }
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("Overlapping Allan deviation ({unit})"),
                ("sans-serif", 20),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d((t0..t1).log_scale(), (d0 * 0.8..d1 * 1.25).log_scale())
            .context("plot")?;
        chart
            .configure_mesh()
            .x_desc("tau (s)")
            .x_label_formatter(&|v| format!("{v}"))
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .y_desc(format!("sigma ({unit})"))
            .draw()
            .context("plot")?;
        for (i, (s, curve)) in mine.iter().enumerate() {
            let color = colors[i % colors.len()];
            chart
                .draw_series(LineSeries::new(
                    curve.iter().map(|p| (p.tau_s, p.deviation)),
                    color.stroke_width(2),
                ))
                .context("plot")?
                .label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()
            .context("plot")?;
    }
    root.present().context("writing the plot")?;
    Ok(())
}
