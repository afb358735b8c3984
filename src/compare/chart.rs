//! The comparison's PNG charts, drawn with plotters into an RGB buffer (labels in the
//! embedded ASCII font, so headless machines need no system font): the success rates as
//! grouped bars with their 95 % intervals as error bars, and the inference time per method
//! as stacked bars (encode, denoise, mapping).

use plotters::prelude::*;

use super::inference::InferenceRow;
use super::{Comparison, DEMONSTRATOR};
use crate::plot::{encode_png, register_font};

const WIDTH_PX: u32 = 1000;
const HEIGHT_PX: u32 = 520;
/// The success axis runs past 100 % to leave the legend a band above the bars.
const Y_TOP_PCT: f64 = 150.0;

/// A row's bar colour: CGP, DP-VT, DP-VM, the demonstrator.
fn colour(row: &str) -> RGBColor {
    match super::row_base(row) {
        "cgp" => RGBColor(31, 119, 180),
        "dp-vt" => RGBColor(255, 127, 14),
        "dp-vm" => RGBColor(44, 160, 44),
        DEMONSTRATOR => RGBColor(150, 150, 150),
        _ => RGBColor(120, 80, 160),
    }
}

fn draw_err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("plotters: {e}")
}

/// Draws the chart's series legend, boxed, at `at`.
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    at: SeriesLabelPosition,
) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .position(at)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(draw_err)
}

fn png(width: u32, height: u32, buf: &[u8]) -> anyhow::Result<Vec<u8>> {
    Ok(encode_png(width, height, buf)?)
}

/// Success rates (%) per task, one bar per method and the demonstrator, each with its 95 %
/// interval.
///
/// # Errors
/// The font or a drawing call failing.
pub fn success_png(c: &Comparison) -> anyhow::Result<Vec<u8>> {
    if !register_font() {
        anyhow::bail!("the embedded font does not load");
    }
    let (w, h) = (WIDTH_PX, HEIGHT_PX);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let groups = c.tasks.len().max(1);
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Success rate per task (mean over checkpoints; bars: 95% Wilson interval)",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(0.0..groups as f64, 0.0..Y_TOP_PCT)
            .map_err(draw_err)?;
        let tasks = c.tasks.clone();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(groups * 2 + 1)
            .x_label_formatter(&|x| {
                let i = x.floor() as usize;
                if (x - i as f64 - 0.5).abs() < 1e-6 {
                    tasks.get(i).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_desc("success (%)")
            .y_labels(16)
            .y_label_formatter(&|y| {
                if *y <= 100.0 + 1e-9 {
                    format!("{y:.0}")
                } else {
                    String::new()
                }
            })
            .light_line_style(WHITE)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(draw_err)?;
        let rows = c.rows.len().max(1) as f64;
        let width = 0.8 / rows;
        for (r, row) in c.rows.iter().enumerate() {
            let col = colour(row);
            let mut first = true;
            for (t, task) in c.tasks.iter().enumerate() {
                let Some(cell) = c.cell(task, row) else {
                    continue;
                };
                let x0 = t as f64 + 0.1 + r as f64 * width;
                let (x1, xm) = (x0 + width * 0.9, x0 + width * 0.45);
                let bar = chart
                    .draw_series(std::iter::once(Rectangle::new(
                        // at least a sliver, so a 0 % bar still shows whose it is
                        [(x0, 0.0), (x1, (100.0 * cell.rate).max(0.8))],
                        col.filled(),
                    )))
                    .map_err(draw_err)?;
                if first {
                    bar.label(super::render::row_label(row))
                        .legend(move |(x, y)| {
                            Rectangle::new([(x, y - 5), (x + 14, y + 5)], col.filled())
                        });
                    first = false;
                }
                let (lo, hi) = (100.0 * cell.ci95[0], 100.0 * cell.ci95[1]);
                let ink = BLACK.stroke_width(2);
                chart
                    .draw_series([
                        PathElement::new(vec![(xm, lo), (xm, hi)], ink),
                        PathElement::new(vec![(xm - width * 0.2, lo), (xm + width * 0.2, lo)], ink),
                        PathElement::new(vec![(xm - width * 0.2, hi), (xm + width * 0.2, hi)], ink),
                    ])
                    .map_err(draw_err)?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("{:.1}%", 100.0 * cell.rate),
                        (x0 + width * 0.2, hi + 6.0),
                        ("sans-serif", 12),
                    )))
                    .map_err(draw_err)?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        root.present().map_err(draw_err)?;
    }
    png(w, h, &buf)
}

/// Inference time per replanning (ms), one stacked bar (encode, denoise, mapping) per
/// (task, method, batch).
///
/// # Errors
/// The font or a drawing call failing.
pub fn inference_png(rows: &[InferenceRow]) -> anyhow::Result<Vec<u8>> {
    if !register_font() {
        anyhow::bail!("the embedded font does not load");
    }
    let bars: Vec<(String, [f64; 3])> = rows
        .iter()
        .flat_map(|r| {
            r.batches.iter().map(move |b| {
                let per = b.batch.max(1) as f64;
                (
                    format!("{} {} b{}", r.task, r.method, b.batch),
                    [b.encode_ms / per, b.denoise_ms / per, b.mapping_ms / per],
                )
            })
        })
        .collect();
    let (w, h) = (WIDTH_PX, 120 + 34 * bars.len().max(1) as u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let top = bars
            .iter()
            .map(|(_, p)| p.iter().sum::<f64>())
            .fold(1.0, f64::max)
            * 1.15;
        let n = bars.len().max(1);
        let labels: Vec<String> = bars.iter().map(|(l, _)| l.clone()).collect();
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Inference time per replanning row (ms): encode | denoise (8 DDIM) | mapping",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(230)
            .build_cartesian_2d(0.0..top, 0.0..n as f64)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(n * 2 + 1)
            .y_label_formatter(&|y| {
                let i = y.floor() as usize;
                if (y - i as f64 - 0.5).abs() < 1e-6 {
                    labels.get(n - 1 - i).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .x_desc("ms per row")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(draw_err)?;
        let parts = [
            ("encode", RGBColor(31, 119, 180)),
            ("denoise", RGBColor(255, 127, 14)),
            ("mapping / decode", RGBColor(44, 160, 44)),
        ];
        for (k, (name, col)) in parts.iter().enumerate() {
            let col = *col;
            let series = bars.iter().enumerate().map(|(i, (_, p))| {
                let y = (n - 1 - i) as f64;
                let x0: f64 = p[..k].iter().sum();
                Rectangle::new([(x0, y + 0.15), (x0 + p[k], y + 0.85)], col.filled())
            });
            chart
                .draw_series(series)
                .map_err(draw_err)?
                .label(*name)
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], col.filled()));
        }
        chart
            .draw_series(bars.iter().enumerate().map(|(i, (_, p))| {
                let y = (n - 1 - i) as f64;
                let total: f64 = p.iter().sum();
                Text::new(
                    format!("{total:.1}"),
                    (total + top * 0.01, y + 0.65),
                    ("sans-serif", 12),
                )
            }))
            .map_err(draw_err)?;
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        root.present().map_err(draw_err)?;
    }
    png(w, h, &buf)
}
