//! The fit panel of `cgp plot`: how closely a stage's deployed model fits fixed training
//! windows at each checkpoint ([`cgp_policy::train::log::FitRecord`]): the objective at
//! each logged diffusion step t, the DDIM sample's mean error against the data, and the
//! sample's step-to-step change against the data's (a jagged plan shows as a change far
//! above the data's), all against training step on a log axis.

use plotters::prelude::*;

use crate::plot::StageCurve;

const PALETTE: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
];

/// The `(step, fit)` points of a stage, where it logged them.
fn points(curve: &StageCurve) -> Vec<(f64, &cgp_policy::train::log::FitRecord)> {
    curve
        .records
        .iter()
        .filter_map(|r| r.fit.as_ref().map(|f| (r.step as f64, f)))
        .collect()
}

/// Whether `curve` has a fit panel.
pub fn has_fit(curve: &StageCurve) -> bool {
    curve.records.iter().any(|r| r.fit.is_some())
}

/// Draws the fit panel of `curve` (which [`has_fit`]).
///
/// # Errors
/// The drawing backend's error, as text.
pub fn draw_fit<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    curve: &StageCurve,
    title: &str,
) -> Result<(), String> {
    let pts = points(curve);
    let values = pts.iter().flat_map(|(_, f)| {
        f.loss_by_t
            .iter()
            .map(|(_, v)| *v)
            .chain([f.sample_error, f.sample_change, f.data_change])
    });
    let finite: Vec<f64> = values.filter(|v| v.is_finite() && *v > 0.0).collect();
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo * 0.8, hi * 1.25)
    } else {
        (1e-4, 1.0)
    };
    let x0 = pts.first().map_or(0.0, |p| p.0);
    let x1 = pts.last().map_or(1.0, |p| p.0).max(x0 + 1.0);
    let last = pts.last().map(|p| p.1);
    let caption = match last {
        Some(f) => format!(
            "{title}: {} fit to fixed training windows; last: sample error {:.4}, change {:.4} (data {:.4})",
            curve.name, f.sample_error, f.sample_change, f.data_change
        ),
        None => format!("{title}: {} fit", curve.name),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(32)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, (lo..hi).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc("normalised units (log scale)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.4}"))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())?;
    let ts: Vec<usize> = pts
        .first()
        .map(|(_, f)| f.loss_by_t.iter().map(|(t, _)| *t).collect())
        .unwrap_or_default();
    for (i, t) in ts.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let line: Vec<(f64, f64)> = pts
            .iter()
            .filter_map(|(s, f)| {
                f.loss_by_t
                    .iter()
                    .find(|(u, _)| u == t)
                    .map(|(_, v)| (*s, v.max(lo)))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(line, colour.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(format!("loss at t = {t}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
    }
    let series: [(
        &str,
        RGBColor,
        fn(&cgp_policy::train::log::FitRecord) -> f64,
    ); 3] = [
        ("DDIM sample: mean |sample - data|", RED, |f| f.sample_error),
        (
            "sample's step-to-step change",
            RGBColor(255, 127, 14),
            |f| f.sample_change,
        ),
        ("data's step-to-step change", BLACK, |f| f.data_change),
    ];
    for (name, colour, value) in series {
        let line: Vec<(f64, f64)> = pts.iter().map(|(s, f)| (*s, value(f).max(lo))).collect();
        chart
            .draw_series(LineSeries::new(line.clone(), colour.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(line.iter().map(|p| Circle::new(*p, 3, colour.filled())))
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

#[cfg(test)]
mod tests {
    use super::*;
    use cgp_policy::train::LossRecord;
    use cgp_policy::train::log::FitRecord;

    fn record(step: u64, fit: bool) -> LossRecord {
        LossRecord {
            step,
            loss: 1.0 / step as f64,
            lr: 1e-4,
            secs: step as f64,
            val_loss: None,
            fit: fit.then(|| FitRecord {
                loss_by_t: vec![(0, 0.1 / step as f64), (99, 0.2 / step as f64)],
                sample_error: 0.5 / step as f64,
                sample_error_state: None,
                sample_change: 0.05,
                data_change: 0.04,
            }),
        }
    }

    #[test]
    fn a_stage_that_logged_its_fit_gets_a_panel_below_the_losses() {
        let dir = std::env::temp_dir().join(format!("cgp-plot-fit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let with = StageCurve {
            name: "diffusion".into(),
            records: (1..=300).map(|s| record(s, s % 100 == 0)).collect(),
        };
        let without = StageCurve {
            name: "diffusion".into(),
            records: (1..=300).map(|s| record(s, false)).collect(),
        };
        assert!(has_fit(&with) && !has_fit(&without));
        let (_, h_with) =
            crate::plot::plot_curves(&[with], "t", &dir.join("with.png")).expect("draws");
        let (_, h_without) =
            crate::plot::plot_curves(&[without], "t", &dir.join("without.png")).expect("draws");
        assert_eq!(h_with, 2 * h_without, "one more panel");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
