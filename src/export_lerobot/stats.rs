//! LeRobot's feature statistics (`meta/stats.json` and the `stats/…` columns of
//! `meta/episodes`), computed exactly over every frame.
//!
//! For a low-dimensional feature of shape `S`, each statistic has shape `S`: it reduces over
//! the frames only (LeRobot's `compute_episode_stats`, `axis=0`). For a camera stream it has
//! shape `[3, 1, 1]`: one value a colour channel, over every pixel of every frame, with the
//! pixels scaled to `[0, 1]` (LeRobot samples frames and down-scales them; we use them all).
//!
//! `std` is the population standard deviation (numpy's default `ddof = 0`); the quantiles
//! [`QUANTILES`] interpolate linearly between order statistics (numpy's default method).

use serde_json::{Value, json};

/// The quantiles LeRobot stores, with their names.
pub const QUANTILES: [(&str, f64); 5] = [
    ("q01", 0.01),
    ("q10", 0.10),
    ("q50", 0.50),
    ("q90", 0.90),
    ("q99", 0.99),
];

/// The statistics of one feature over a set of frames, each a flat vector in the
/// statistic's shape [`Self::shape`].
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureStats {
    /// The shape of every statistic but `count`.
    pub shape: Vec<usize>,
    /// Whether min and max are integers (an `int64` feature).
    pub integer: bool,
    /// Element-wise minimum.
    pub min: Vec<f64>,
    /// Element-wise maximum.
    pub max: Vec<f64>,
    /// Element-wise mean.
    pub mean: Vec<f64>,
    /// Element-wise population standard deviation.
    pub std: Vec<f64>,
    /// Frames counted.
    pub count: usize,
    /// The [`QUANTILES`], in order, each element-wise.
    pub quantiles: Vec<Vec<f64>>,
}

/// The `q`-quantile of sorted `v` (linear interpolation).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

impl FeatureStats {
    /// The statistics of `rows` frames of `row_len` values each (`values` row-major), with
    /// statistic shape `shape` (its product is `row_len`).
    #[must_use]
    pub fn low_dim(values: &[f64], rows: usize, shape: &[usize], integer: bool) -> Self {
        let row_len: usize = shape.iter().product();
        let mut s = Self {
            shape: shape.to_vec(),
            integer,
            min: Vec::with_capacity(row_len),
            max: Vec::with_capacity(row_len),
            mean: Vec::with_capacity(row_len),
            std: Vec::with_capacity(row_len),
            count: rows,
            quantiles: vec![Vec::with_capacity(row_len); QUANTILES.len()],
        };
        let mut column = Vec::with_capacity(rows);
        for j in 0..row_len {
            column.clear();
            column.extend((0..rows).map(|i| values[i * row_len + j]));
            column.sort_by(f64::total_cmp);
            let n = column.len().max(1) as f64;
            let mean = column.iter().sum::<f64>() / n;
            let var = column.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
            let empty = column.is_empty();
            s.min.push(if empty { 0.0 } else { column[0] });
            s.max.push(column.last().copied().unwrap_or(0.0));
            s.mean.push(mean);
            s.std.push(var.sqrt());
            for (k, (_, q)) in QUANTILES.iter().enumerate() {
                s.quantiles[k].push(if empty { 0.0 } else { quantile(&column, *q) });
            }
        }
        s
    }

    /// The per-channel statistics of `frames` RGB frames (`rgb`: `frames × H × W × 3`), in
    /// `[0, 1]`, shape `[3, 1, 1]`. Exact: a 256-bin histogram a channel.
    #[must_use]
    pub fn image(rgb: &[u8], frames: usize) -> Self {
        let mut hist = [[0u64; 256]; 3];
        for px in rgb.chunks_exact(3) {
            for c in 0..3 {
                hist[c][usize::from(px[c])] += 1;
            }
        }
        Self::from_histograms(&hist, frames)
    }

    /// The statistics of per-channel histograms of 8-bit values (see [`Self::image`]).
    #[must_use]
    pub fn from_histograms(hist: &[[u64; 256]; 3], frames: usize) -> Self {
        let mut s = Self {
            shape: vec![3, 1, 1],
            integer: false,
            min: vec![],
            max: vec![],
            mean: vec![],
            std: vec![],
            count: frames,
            quantiles: vec![Vec::new(); QUANTILES.len()],
        };
        for h in hist {
            let n: u64 = h.iter().sum();
            let nf = n.max(1) as f64;
            let level = |v: usize| v as f64 / 255.0;
            let mean = h
                .iter()
                .enumerate()
                .map(|(v, c)| level(v) * *c as f64)
                .sum::<f64>()
                / nf;
            let var = h
                .iter()
                .enumerate()
                .map(|(v, c)| (level(v) - mean).powi(2) * *c as f64)
                .sum::<f64>()
                / nf;
            s.min.push(h.iter().position(|c| *c > 0).map_or(0.0, level));
            s.max
                .push(h.iter().rposition(|c| *c > 0).map_or(0.0, level));
            s.mean.push(mean);
            s.std.push(var.sqrt());
            // the k-th smallest value (0-based) from the cumulative counts
            let nth = |k: u64| {
                let mut seen = 0;
                for (v, c) in h.iter().enumerate() {
                    seen += c;
                    if seen > k {
                        return level(v);
                    }
                }
                0.0
            };
            for (k, (_, q)) in QUANTILES.iter().enumerate() {
                let pos = q * n.saturating_sub(1) as f64;
                let (lo, hi) = (pos.floor() as u64, pos.ceil() as u64);
                let (a, b) = (nth(lo), nth(hi));
                s.quantiles[k].push(a + (b - a) * (pos - lo as f64));
            }
        }
        s
    }

    /// The named statistics in `(name, values)` order: min, max, mean, std, then the
    /// quantiles (`count` apart: it is one integer).
    #[must_use]
    pub fn named(&self) -> Vec<(&'static str, &[f64])> {
        let mut out: Vec<(&'static str, &[f64])> = vec![
            ("min", &self.min),
            ("max", &self.max),
            ("mean", &self.mean),
            ("std", &self.std),
        ];
        for (k, (name, _)) in QUANTILES.iter().enumerate() {
            out.push((name, &self.quantiles[k]));
        }
        out
    }

    /// As `stats.json` stores it: each statistic a nested list in [`Self::shape`].
    #[must_use]
    pub fn to_json(&self) -> Value {
        let mut out = serde_json::Map::new();
        for (name, values) in self.named() {
            let int = self.integer && (name == "min" || name == "max");
            out.insert(name.to_owned(), nest(values, &self.shape, int));
        }
        out.insert("count".into(), json!([self.count]));
        Value::Object(out)
    }
}

/// `values` as nested JSON lists of `shape` (integers if `int`).
fn nest(values: &[f64], shape: &[usize], int: bool) -> Value {
    match shape {
        [] | [_] => Value::Array(
            values
                .iter()
                .map(|v| if int { json!(*v as i64) } else { json!(v) })
                .collect(),
        ),
        [_, rest @ ..] => {
            let inner: usize = rest.iter().product();
            Value::Array(
                values
                    .chunks(inner.max(1))
                    .map(|c| nest(c, rest, int))
                    .collect(),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_match_numpy_conventions() {
        // two elements a row, 5 rows: column 0 = 0..5, column 1 = 10 × that
        let values: Vec<f64> = (0..5)
            .flat_map(|i| [f64::from(i), f64::from(10 * i)])
            .collect();
        let s = FeatureStats::low_dim(&values, 5, &[2], false);
        assert_eq!(s.min, [0.0, 0.0]);
        assert_eq!(s.max, [4.0, 40.0]);
        assert_eq!(s.mean, [2.0, 20.0]);
        assert!((s.std[0] - 2f64.sqrt()).abs() < 1e-12); // population std
        // np.quantile([0,1,2,3,4], 0.1) == 0.4
        assert!((s.quantiles[1][0] - 0.4).abs() < 1e-12);
        assert!((s.quantiles[2][1] - 20.0).abs() < 1e-12);
        // an image: channel 0 all 255, channel 1 half 0 half 255, channel 2 all 51
        let rgb = [255, 0, 51, 255, 255, 51];
        let im = FeatureStats::image(&rgb, 1);
        assert_eq!(im.shape, [3, 1, 1]);
        assert_eq!(im.mean, [1.0, 0.5, 0.2]);
        assert_eq!(im.std[1], 0.5);
        assert_eq!(im.quantiles[2], [1.0, 0.5, 0.2]);
        assert_eq!(im.min[1], 0.0);
        let j = im.to_json();
        assert_eq!(j["mean"], json!([[[1.0]], [[0.5]], [[0.2]]]));
        assert_eq!(j["count"], json!([1]));
        let ints = FeatureStats::low_dim(&[1.0, 3.0], 2, &[1], true).to_json();
        assert_eq!(ints["max"], json!([3]));
        assert_eq!(ints["mean"], json!([2.0]));
    }
}
