//! Learning curves: success rate against training step, one line per eval folder (a
//! method's rollouts on held-out seeds, or from its training starts, drawn dashed), one
//! panel per task, each checkpoint's rate with its 95 % Wilson interval. This is how a
//! recipe is chosen and how "more steps would help" is shown rather than guessed: `cgp
//! eval --last K` gives K points per curve.

use std::path::{Path, PathBuf};

use anyhow::Context;
use plotters::prelude::*;

use crate::compare::row_key;
use crate::eval::record::{Rate, SUMMARY_JSON, Summary};
use crate::plot::{register_font, write_png};

/// One eval's curve.
#[derive(Debug, Clone, PartialEq)]
pub struct LearningCurve {
    /// The task.
    pub task: String,
    /// The row name (`DP-S`, `DP-S (training starts)`, …).
    pub label: String,
    /// Whether the rollouts start from the run's training demos.
    pub training_starts: bool,
    /// `(training step, rate)` per checkpoint, by step.
    pub points: Vec<(u64, Rate)>,
    /// The eval folder.
    pub source: PathBuf,
}

/// Reads the learning curves of finished eval folders.
///
/// # Errors
/// A folder without `summary.json`, or one whose checkpoints and rates disagree, named.
pub fn read_learning_curves(evals: &[PathBuf]) -> anyhow::Result<Vec<LearningCurve>> {
    if evals.is_empty() {
        anyhow::bail!("give at least one eval folder");
    }
    let mut curves = Vec::new();
    for dir in evals {
        let path = dir.join(SUMMARY_JSON);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{} is not a finished `cgp eval` folder", dir.display()))?;
        let summary: Summary = serde_json::from_str(&text)
            .with_context(|| format!("{}: not an eval summary", path.display()))?;
        let id = &summary.eval;
        let mut points = Vec::new();
        for rate in &summary.per_checkpoint {
            let step = id
                .checkpoints
                .iter()
                .find(|c| c.name == rate.checkpoint)
                .map(|c| c.step)
                .with_context(|| {
                    format!(
                        "{}: checkpoint {} has a rate but is not in the eval",
                        path.display(),
                        rate.checkpoint
                    )
                })?;
            points.push((step, rate.rate.clone()));
        }
        points.sort_by_key(|p| p.0);
        curves.push(LearningCurve {
            task: id.task.clone(),
            label: row_key(id.row_name(), id.from_training_demos()),
            training_starts: id.from_training_demos(),
            points,
            source: dir.clone(),
        });
    }
    Ok(curves)
}

const WIDTH_PX: u32 = 1000;
const PANEL_HEIGHT_PX: u32 = 420;
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Draws `curves` as the PNG `out` (one panel per task, in the order the tasks first
/// appear); its size in px.
///
/// # Errors
/// The font or the output, named.
pub fn plot_learning_curves(curves: &[LearningCurve], out: &Path) -> anyhow::Result<(u32, u32)> {
    if !register_font() {
        anyhow::bail!("the embedded font does not load");
    }
    let mut tasks: Vec<&str> = Vec::new();
    for c in curves {
        if !tasks.contains(&c.task.as_str()) {
            tasks.push(&c.task);
        }
    }
    let (w, h) = (WIDTH_PX, PANEL_HEIGHT_PX * tasks.len().max(1) as u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
        let panels = root.split_evenly((tasks.len().max(1), 1));
        for (area, task) in panels.iter().zip(&tasks) {
            let of_task: Vec<&LearningCurve> = curves.iter().filter(|c| c.task == *task).collect();
            draw_task(area, task, &of_task).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        root.present().map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    write_png(out, w, h, &buf)?;
    Ok((w, h))
}

fn draw_task<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    task: &str,
    curves: &[&LearningCurve],
) -> Result<(), String> {
    let steps = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0 as f64));
    let x0 = steps.clone().fold(f64::INFINITY, f64::min);
    let x1 = steps.fold(f64::NEG_INFINITY, f64::max);
    let (x0, x1) = if x0.is_finite() && x1 > x0 {
        let pad = 0.05 * (x1 - x0);
        ((x0 - pad).max(0.0), x1 + pad)
    } else {
        let x = if x0.is_finite() { x0 } else { 0.0 };
        ((x - 100.0).max(0.0), x + 100.0)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{task}: success rate by training step (95 % Wilson intervals)"),
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(32)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, 0.0..1.0)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("training step")
        .y_desc("success rate")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{:.0} %", y * 100.0))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())?;
    // the same method keeps its colour on both of its curves
    let mut bases: Vec<&str> = Vec::new();
    for c in curves {
        let base = c
            .label
            .strip_suffix(crate::compare::TRAINING_STARTS)
            .unwrap_or(&c.label);
        if !bases.contains(&base) {
            bases.push(base);
        }
    }
    for c in curves {
        let base = c
            .label
            .strip_suffix(crate::compare::TRAINING_STARTS)
            .unwrap_or(&c.label);
        let colour = PALETTE[bases.iter().position(|b| *b == base).unwrap_or(0) % PALETTE.len()];
        let pts: Vec<(f64, f64)> = c.points.iter().map(|(s, r)| (*s as f64, r.rate)).collect();
        let style = colour.stroke_width(2);
        let legend = format!(
            "{} ({} episodes per point)",
            c.label,
            c.points.first().map_or(0, |p| p.1.episodes)
        );
        if c.training_starts {
            chart
                .draw_series(DashedLineSeries::new(pts.clone(), 8, 5, style))
                .map_err(|e| e.to_string())?
                .label(legend)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        } else {
            chart
                .draw_series(LineSeries::new(pts.clone(), style))
                .map_err(|e| e.to_string())?
                .label(legend)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        chart
            .draw_series(c.points.iter().map(|(s, r)| {
                PathElement::new(vec![(*s as f64, r.ci95[0]), (*s as f64, r.ci95[1])], colour)
            }))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(pts.iter().map(|p| Circle::new(*p, 3, colour.filled())))
            .map_err(|e| e.to_string())?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())
}
