//! SVG plots (plotters' SVG backend needs no fonts or system libraries).

use std::path::Path;

use anyhow::{anyhow, Context};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

pub type Series = (&'static str, Vec<(f64, f64)>);

const COLOURS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
];

fn bounds<'a>(series: impl Iterator<Item = &'a (f64, f64)>) -> (f64, f64, f64, f64) {
    let mut b = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in series {
        if x.is_finite() && y.is_finite() {
            b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
        }
    }
    if b.0 > b.1 {
        return (0.0, 1.0, 0.0, 1.0);
    }
    let pad = |lo: f64, hi: f64| {
        let p = ((hi - lo) * 0.05).max(1e-3);
        (lo - p, hi + p)
    };
    let (x0, x1) = pad(b.0, b.1);
    let (y0, y1) = pad(b.2, b.3);
    (x0, x1, y0, y1)
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plot: {e}")
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Every series as a coloured line, with its legend.
fn draw_lines<'b>(chart: &mut Chart<'b, 'b>, series: &[Series]) -> anyhow::Result<()> {
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
            .map_err(err)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// A top view with equal axes (x east, y north, metres).
pub fn xy(path: &Path, title: &str, series: &[Series]) -> anyhow::Result<()> {
    let (mut x0, mut x1, mut y0, mut y1) = bounds(series.iter().flat_map(|s| s.1.iter()));
    // Equal scale: widen the narrower axis.
    let (w, h) = (x1 - x0, y1 - y0);
    if w > h {
        let c = 0.5 * (y0 + y1);
        (y0, y1) = (c - 0.5 * w, c + 0.5 * w);
    } else {
        let c = 0.5 * (x0 + x1);
        (x0, x1) = (c - 0.5 * h, c + 0.5 * h);
    }
    let root = SVGBackend::new(path, (720, 720)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("east (m)")
        .y_desc("north (m)")
        .draw()
        .map_err(err)?;
    draw_lines(&mut chart, series)?;
    root.present()
        .map_err(err)
        .with_context(|| format!("writing {}", path.display()))
}

/// One panel of a stacked time-series figure.
pub struct Panel {
    pub title: &'static str,
    pub series: Vec<Series>,
}

/// Panels stacked vertically, sharing the time axis (s).
pub fn time_series(path: &Path, panels: &[Panel]) -> anyhow::Result<()> {
    let rows = panels.len().max(1);
    let height = u32::try_from(260 * rows).unwrap_or(1040);
    let root = SVGBackend::new(path, (900, height)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((rows, 1));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let (x0, x1, y0, y1) = bounds(panel.series.iter().flat_map(|s| s.1.iter()));
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .draw()
            .map_err(err)?;
        draw_lines(&mut chart, &panel.series)?;
    }
    root.present().map_err(err)
}
