//! PNG plots of a report: error against horizon per method, and the pairwise joint distances of
//! a generated and a true window.

use std::path::Path;

use glam::Vec3;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf32;
use plotters::prelude::*;

use crate::EvalError;
use crate::report::Report;

const FONT: &str = "sans-serif";

fn plot_error(e: impl std::fmt::Display) -> EvalError {
    EvalError::Plot(e.to_string())
}

/// Registers the embedded font once (plotters draws no text without one).
fn register_font() -> Result<(), EvalError> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
            .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(EvalError::Plot("cannot load the embedded font".into()))
    }
}

type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf32, RangedCoordf32>>;

/// A white 900x540 chart of `frames` by `0..top` with a caption and labelled axes.
fn chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    title: &str,
    frames: usize,
    top: f32,
    (x_desc, y_desc): (&str, &str),
) -> Result<Chart<'a, 'b>, EvalError> {
    root.fill(&WHITE).map_err(plot_error)?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f32..frames as f32, 0f32..top * 1.05)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 14))
        .draw()
        .map_err(plot_error)?;
    Ok(chart)
}

/// Draws the legend and writes the file.
fn finish<'a, 'b: 'a>(
    mut chart: Chart<'a, 'b>,
    root: &DrawingArea<BitMapBackend<'b>, Shift>,
) -> Result<(), EvalError> {
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error)?;
    root.present().map_err(plot_error)
}

/// A legend entry: a short line in the series' colour.
fn legend(colour: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2))
}

const COLOURS: [RGBColor; 8] = [
    RGBColor(0xd9, 0x4f, 0x3d),
    RGBColor(0x2f, 0x6f, 0xb5),
    RGBColor(0x3a, 0x9e, 0x5b),
    RGBColor(0x8e, 0x5a, 0xb3),
    RGBColor(0xe0, 0x9a, 0x2b),
    RGBColor(0x55, 0x55, 0x55),
    RGBColor(0x1f, 0xa5, 0xa8),
    RGBColor(0xb5, 0x4f, 0x8a),
];

/// Mean joint position error at each generated frame of the long conditions, one line per
/// method (the ground truth's is zero and left out).
pub fn error_against_horizon(report: &Report, path: &Path) -> Result<(), EvalError> {
    register_font()?;
    let rows: Vec<_> = report
        .methods
        .iter()
        .filter(|m| m.kind != "ground truth" && !m.error_curve.is_empty())
        .collect();
    let frames = rows.iter().map(|m| m.error_curve.len()).max().unwrap_or(1);
    let top = rows
        .iter()
        .flat_map(|m| m.error_curve.iter().copied())
        .filter(|v| v.is_finite())
        .fold(0.01f32, f32::max);
    let root = BitMapBackend::new(path, (900, 540)).into_drawing_area();
    let title = format!("{}: error against horizon", report.dataset);
    let axes = (
        "generated frame (keyposes every 50-70 frames)",
        "mean joint position error (m)",
    );
    let mut chart = chart(&root, &title, frames, top, axes)?;
    for (i, m) in rows.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(
                m.error_curve
                    .iter()
                    .enumerate()
                    .map(|(t, &e)| (t as f32, e)),
                colour.stroke_width(2),
            ))
            .map_err(plot_error)?
            .label(m.label.clone())
            .legend(legend(colour));
    }
    finish(chart, &root)
}

/// A named pair of joints, one on each character.
#[derive(Clone, Debug)]
pub struct JointPair {
    pub label: String,
    pub a: usize,
    pub b: usize,
}

/// Distances of joint pairs between the two characters over one window, true (solid) and
/// generated (dashed).
pub fn pair_distances(
    title: &str,
    truth: &[Vec<Vec<Vec3>>; 2],
    generated: &[Vec<Vec<Vec3>>; 2],
    pairs: &[JointPair],
    path: &Path,
) -> Result<(), EvalError> {
    register_font()?;
    let distance = |seq: &[Vec<Vec<Vec3>>; 2], p: &JointPair| -> Vec<(f32, f32)> {
        seq[0]
            .iter()
            .zip(&seq[1])
            .enumerate()
            .map(|(t, (a, b))| (t as f32, a[p.a].distance(b[p.b])))
            .collect()
    };
    let frames = truth[0].len().max(1);
    type Line = Vec<(f32, f32)>;
    let lines: Vec<(Line, Line)> = pairs
        .iter()
        .map(|p| (distance(truth, p), distance(generated, p)))
        .collect();
    let top = lines
        .iter()
        .flat_map(|(t, g)| t.iter().chain(g))
        .map(|p| p.1)
        .filter(|v| v.is_finite())
        .fold(0.1f32, f32::max);
    let root = BitMapBackend::new(path, (900, 540)).into_drawing_area();
    let axes = (
        "generated frame",
        "distance (m): truth solid, generated dashed",
    );
    let mut chart = chart(&root, title, frames, top, axes)?;
    for (i, (p, (t, g))) in pairs.iter().zip(lines).enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(t, colour.stroke_width(2)))
            .map_err(plot_error)?
            .label(p.label.clone())
            .legend(legend(colour));
        chart
            .draw_series(DashedLineSeries::new(g, 6, 4, colour.stroke_width(2)))
            .map_err(plot_error)?;
    }
    finish(chart, &root)
}
