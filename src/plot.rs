//! PNG loss curves of a training run (and, below them, the fit panels of
//! [`crate::plot_fit`] for a stage that logged its fit): one panel per stage (`loss_<stage>.jsonl`, in the
//! order the stages ran), the loss of every step in a light line, its centred moving
//! mean over [`SMOOTH_STEPS`] steps in a dark one, and the validation loss (held-out
//! episodes, where the log has it) in orange with a marker per measurement, on a log
//! axis when the losses span more than [`LOG_AXIS_ABOVE`]×. Drawn with plotters into an RGB
//! buffer and written with the `png` crate; the labels use an embedded ASCII subset of
//! DejaVu Sans (`assets/fonts/`), so no system font is needed on a headless machine.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use cgp_policy::train::{LossRecord, log};

/// Width of the moving mean, steps.
pub const SMOOTH_STEPS: usize = 50;
/// The embedded label font.
const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans-ascii.ttf");

/// Registers the embedded font as plotters' `sans-serif` (a second registration is
/// harmless); whether it loaded.
pub fn register_font() -> bool {
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
}
/// Plot size: width, and height per stage panel, px.
const WIDTH_PX: u32 = 900;
const PANEL_HEIGHT_PX: u32 = 300;
/// The order CGP's stages run in; other stages follow by name.
const STAGE_ORDER: [&str; 3] = ["vae", "mapping", "diffusion"];

/// A plot that could not be made, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The run folder has no loss logs.
    #[error("{0}: no loss_<stage>.jsonl logs (is it a `cgp train` run folder?)")]
    NoLogs(PathBuf),
    /// A log could not be read.
    #[error("reading a loss log")]
    Log(#[from] log::LogError),
    /// The run folder or the output could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Drawing failed.
    #[error("drawing {path}: {reason}")]
    Draw {
        /// The output.
        path: PathBuf,
        /// What plotters said.
        reason: String,
    },
    /// The PNG encoder failed.
    #[error("{path}: {source}")]
    Png {
        /// The output.
        path: PathBuf,
        /// The cause.
        source: png::EncodingError,
    },
}

/// One stage's curve.
#[derive(Debug, Clone)]
pub struct StageCurve {
    /// The stage.
    pub name: String,
    /// Its log.
    pub records: Vec<LossRecord>,
}

/// The stages' logs of `run`, in running order.
///
/// # Errors
/// [`PlotError::NoLogs`], or the log's error naming the file.
pub fn read_curves(run: &Path) -> Result<Vec<StageCurve>, PlotError> {
    let io = |source| PlotError::Io {
        path: run.to_owned(),
        source,
    };
    let mut names = Vec::new();
    for entry in std::fs::read_dir(run).map_err(io)? {
        let name = entry
            .map_err(io)?
            .file_name()
            .to_string_lossy()
            .into_owned();
        if let Some(stage) = name
            .strip_prefix("loss_")
            .and_then(|n| n.strip_suffix(".jsonl"))
        {
            names.push(stage.to_owned());
        }
    }
    names.sort_by_key(|n| {
        (
            STAGE_ORDER
                .iter()
                .position(|s| s == n)
                .unwrap_or(STAGE_ORDER.len()),
            n.clone(),
        )
    });
    let mut out = Vec::new();
    for name in names {
        let records = log::read(run.join(format!("loss_{name}.jsonl")))?;
        if !records.is_empty() {
            out.push(StageCurve { name, records });
        }
    }
    if out.is_empty() {
        return Err(PlotError::NoLogs(run.to_owned()));
    }
    Ok(out)
}

/// The centred moving mean of `values` over `width` points (the window shrinks to fit at
/// either end).
#[must_use]
pub fn moving_mean(values: &[f64], width: usize) -> Vec<f64> {
    let half = width.max(1) / 2;
    let mut prefix = Vec::with_capacity(values.len() + 1);
    prefix.push(0.0);
    for v in values {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + v);
    }
    (0..values.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(half), (i + half + 1).min(values.len()));
            (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

fn draw_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |reason| PlotError::Draw {
        path: path.to_owned(),
        reason,
    }
}

/// Draws `curves` as the PNG `out`; its size in px.
///
/// # Errors
/// [`PlotError`] naming the output.
pub fn plot_curves(
    curves: &[StageCurve],
    title: &str,
    out: &Path,
) -> Result<(u32, u32), PlotError> {
    let err = draw_err(out);
    if !register_font() {
        return Err(err("the embedded font does not load".into()));
    }
    // one panel per stage, then one per stage that logged its fit
    let fits: Vec<&StageCurve> = curves
        .iter()
        .filter(|c| crate::plot_fit::has_fit(c))
        .collect();
    let panels_n = curves.len().max(1) + fits.len();
    let (w, h) = (WIDTH_PX, PANEL_HEIGHT_PX * panels_n as u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let panels = root.split_evenly((panels_n, 1));
        for (area, curve) in panels.iter().zip(curves) {
            draw_stage(area, curve, title).map_err(&err)?;
        }
        for (area, curve) in panels.iter().skip(curves.len()).zip(&fits) {
            crate::plot_fit::draw_fit(area, curve, title).map_err(&err)?;
        }
        root.present().map_err(|e| err(e.to_string()))?;
    }
    write_png(out, w, h, &buf)?;
    Ok((w, h))
}

fn draw_stage<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    curve: &StageCurve,
    title: &str,
) -> Result<(), String> {
    let steps: Vec<f64> = curve.records.iter().map(|r| r.step as f64).collect();
    let losses: Vec<f64> = curve
        .records
        .iter()
        .map(|r| r.loss.max(f64::MIN_POSITIVE))
        .collect();
    let smooth = moving_mean(&losses, SMOOTH_STEPS);
    let val: Vec<(f64, f64)> = curve
        .records
        .iter()
        .filter_map(|r| {
            r.val_loss
                .map(|v| (r.step as f64, v.max(f64::MIN_POSITIVE)))
        })
        .collect();
    let finite = losses
        .iter()
        .copied()
        .chain(val.iter().map(|(_, v)| *v))
        .filter(|v| v.is_finite());
    let lo = finite.clone().fold(f64::INFINITY, f64::min);
    let hi = finite.fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (lo.max(1e-6) * 0.5, lo.max(1e-6) * 2.0)
    };
    let x0 = steps.first().copied().unwrap_or(0.0);
    let x1 = steps.last().copied().unwrap_or(1.0).max(x0 + 1.0);
    let last = curve.records.last().map_or(0.0, |r| r.loss);
    let head = |v: &[f64]| {
        v.iter().take(SMOOTH_STEPS).sum::<f64>() / v.len().clamp(1, SMOOTH_STEPS) as f64
    };
    let tail = |v: &[f64]| {
        let n = v.len().clamp(1, SMOOTH_STEPS);
        v.iter().rev().take(n).sum::<f64>() / n as f64
    };
    let val_words = match (val.first(), val.last()) {
        (Some(a), Some(b)) => format!(", validation {:.4} -> {:.4}", a.1, b.1),
        _ => String::new(),
    };
    let caption = format!(
        "{title}: {} stage, {} steps, loss {:.4} -> {:.4} (means of the first and last {SMOOTH_STEPS}){val_words}",
        curve.name,
        curve.records.len(),
        if losses.is_empty() {
            last
        } else {
            head(&losses)
        },
        if losses.is_empty() {
            last
        } else {
            tail(&losses)
        },
    );
    let builder = |area| {
        let mut b = ChartBuilder::on(area);
        b.caption(caption.clone(), ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(32)
            .y_label_area_size(64);
        b
    };
    let series = Series {
        steps: &steps,
        losses: &losses,
        smooth: &smooth,
        val: &val,
    };
    // a log axis when the loss spans more than a decade and a half; else a linear one
    if hi / lo > LOG_AXIS_ABOVE {
        let mut chart = builder(area)
            .build_cartesian_2d(x0..x1, (lo * 0.9..hi * 1.1).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("step")
            .y_desc("loss (log scale)")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.3}"))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
        series.draw(&mut chart)
    } else {
        let pad = 0.05 * (hi - lo);
        let mut chart = builder(area)
            .build_cartesian_2d(x0..x1, (lo - pad).max(0.0)..hi + pad)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("step")
            .y_desc("loss")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.3}"))
            .y_labels(8)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
        series.draw(&mut chart)
    }
}

/// Above this max / min ratio of a stage's loss its axis is logarithmic.
const LOG_AXIS_ABOVE: f64 = 30.0;

/// A stage's points.
struct Series<'a> {
    steps: &'a [f64],
    losses: &'a [f64],
    smooth: &'a [f64],
    /// `(step, validation loss)`.
    val: &'a [(f64, f64)],
}

impl Series<'_> {
    fn draw<'a, DB, Y>(
        &self,
        chart: &mut ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    ) -> Result<(), String>
    where
        DB: DrawingBackend + 'a,
        Y: Ranged<ValueType = f64>,
    {
        let light = RGBColor(150, 180, 230);
        chart
            .draw_series(LineSeries::new(
                self.steps.iter().copied().zip(self.losses.iter().copied()),
                light,
            ))
            .map_err(|e| e.to_string())?
            .label("train loss, every step")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], light));
        chart
            .draw_series(LineSeries::new(
                self.steps.iter().copied().zip(self.smooth.iter().copied()),
                BLUE.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(format!("centred moving mean, {SMOOTH_STEPS} steps"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
        if !self.val.is_empty() {
            let orange = RGBColor(230, 120, 20);
            chart
                .draw_series(LineSeries::new(
                    self.val.iter().copied(),
                    orange.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label("validation loss (held-out episodes)")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], orange.stroke_width(2))
                });
            chart
                .draw_series(self.val.iter().map(|p| Circle::new(*p, 3, orange.filled())))
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())
    }
}

/// Writes an RGB buffer as a PNG.
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn write_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), PlotError> {
    let io = |source| PlotError::Io {
        path: path.to_owned(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let bytes = encode_png(width, height, rgb).map_err(|source| PlotError::Png {
        path: path.to_owned(),
        source,
    })?;
    std::fs::write(path, bytes).map_err(io)
}

/// An RGB buffer (`height × width × 3` bytes) as the bytes of a PNG file.
///
/// # Errors
/// The encoder's, for a buffer of another size.
pub fn encode_png(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_moving_mean_is_centred() {
        assert_eq!(moving_mean(&[2.0, 4.0, 6.0, 8.0], 2), [3.0, 4.0, 6.0, 7.0]);
        assert_eq!(moving_mean(&[1.0], 50), [1.0]);
    }

    #[test]
    fn a_run_plots_to_a_png_and_a_folder_without_logs_is_named() {
        let dir = std::env::temp_dir().join(format!("cgp-plot-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        assert!(matches!(read_curves(&dir), Err(PlotError::NoLogs(_))));
        let mut text = String::new();
        for step in 1..=120u64 {
            let loss = 1.0 / (step as f64).sqrt();
            text.push_str(&format!(
                "{{\"step\":{step},\"loss\":{loss},\"lr\":0.0001,\"secs\":{step}}}\n"
            ));
        }
        std::fs::write(dir.join("loss_diffusion.jsonl"), &text).expect("log");
        std::fs::write(dir.join("loss_vae.jsonl"), &text).expect("log");
        let curves = read_curves(&dir).expect("curves");
        assert_eq!(
            curves.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(),
            ["vae", "diffusion"]
        );
        let out = dir.join("loss.png");
        let (w, h) = plot_curves(&curves, "test", &out).expect("plotted");
        assert_eq!((w, h), (WIDTH_PX, 2 * PANEL_HEIGHT_PX));
        let bytes = std::fs::read(&out).expect("png");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
