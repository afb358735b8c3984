//! The min-max normaliser of diffusion_policy's `LinearNormalizer` (mode `limits`): each
//! dimension of a key is mapped affinely from its data range onto [−1, 1]. A dimension
//! whose range is below `1e-4` is only re-centred (scale 1), so constant features map to
//! 0 rather than blowing up. It is serialised next to the weights of every checkpoint.

use serde::{Deserialize, Serialize};

/// Ranges narrower than this are treated as constant.
const RANGE_EPS: f64 = 1e-4;

/// A bad fit or a mismatched input, named.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum NormalizerError {
    /// No rows, a zero width, or a flat buffer that is not a whole number of rows.
    #[error("normalizer {key}: {len} values are not a positive number of rows of width {dim}")]
    BadShape {
        /// The key (e.g. `state`).
        key: String,
        /// Values given.
        len: usize,
        /// Row width.
        dim: usize,
    },
    /// NaN or inf in the data.
    #[error("normalizer {key}: value {value} at row {row}, column {col} is not finite")]
    NonFinite {
        /// The key.
        key: String,
        /// Row.
        row: usize,
        /// Column.
        col: usize,
        /// The value.
        value: f64,
    },
}

/// Per-dimension affine map `y = scale · x + offset` onto [−1, 1].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinMaxNormalizer {
    /// The data key this normaliser belongs to.
    pub key: String,
    /// Per-dimension scale.
    pub scale: Vec<f64>,
    /// Per-dimension offset.
    pub offset: Vec<f64>,
}

impl MinMaxNormalizer {
    /// Fits the ranges of row-major `data` with rows of width `dim`.
    ///
    /// # Errors
    /// [`NormalizerError`] for an empty or ragged buffer or a non-finite value.
    pub fn fit(key: &str, data: &[f64], dim: usize) -> Result<Self, NormalizerError> {
        if dim == 0 || data.is_empty() || !data.len().is_multiple_of(dim) {
            return Err(NormalizerError::BadShape {
                key: key.to_owned(),
                len: data.len(),
                dim,
            });
        }
        let mut lo = vec![f64::INFINITY; dim];
        let mut hi = vec![f64::NEG_INFINITY; dim];
        for (row, values) in data.chunks_exact(dim).enumerate() {
            for (col, &value) in values.iter().enumerate() {
                if !value.is_finite() {
                    return Err(NormalizerError::NonFinite {
                        key: key.to_owned(),
                        row,
                        col,
                        value,
                    });
                }
                lo[col] = lo[col].min(value);
                hi[col] = hi[col].max(value);
            }
        }
        let (scale, offset) = lo
            .iter()
            .zip(&hi)
            .map(|(&l, &h)| {
                if h - l < RANGE_EPS {
                    (1.0, -0.5 * (l + h))
                } else {
                    (2.0 / (h - l), -1.0 - 2.0 * l / (h - l))
                }
            })
            .unzip();
        Ok(Self {
            key: key.to_owned(),
            scale,
            offset,
        })
    }

    /// Row width.
    pub fn dim(&self) -> usize {
        self.scale.len()
    }

    /// Normalises row-major values in place.
    ///
    /// # Errors
    /// [`NormalizerError::BadShape`] when the buffer is not whole rows of [`Self::dim`].
    pub fn normalize(&self, values: &mut [f64]) -> Result<(), NormalizerError> {
        self.apply(values, |x, s, o| s * x + o)
    }

    /// Maps normalised values back to data units, in place.
    ///
    /// # Errors
    /// As [`Self::normalize`].
    pub fn unnormalize(&self, values: &mut [f64]) -> Result<(), NormalizerError> {
        self.apply(values, |y, s, o| (y - o) / s)
    }

    fn apply(
        &self,
        values: &mut [f64],
        f: impl Fn(f64, f64, f64) -> f64,
    ) -> Result<(), NormalizerError> {
        let dim = self.dim();
        if dim == 0 || !values.len().is_multiple_of(dim) {
            return Err(NormalizerError::BadShape {
                key: self.key.clone(),
                len: values.len(),
                dim,
            });
        }
        for row in values.chunks_exact_mut(dim) {
            for ((v, &s), &o) in row.iter_mut().zip(&self.scale).zip(&self.offset) {
                *v = f(*v, s, o);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_the_data_range_onto_minus_one_one_and_back() {
        let data = [0.0, 5.0, 1.0, 2.0, 5.0, 3.0, 4.0, 5.0, -1.0];
        let norm = MinMaxNormalizer::fit("state", &data, 3).expect("fits");
        let mut x = data;
        norm.normalize(&mut x).expect("whole rows");
        assert_eq!(&x[0..3], &[-1.0, 0.0, 0.0]);
        assert_eq!(&x[6..9], &[1.0, 0.0, -1.0]);
        assert!(x.iter().all(|v| (-1.0..=1.0).contains(v)));
        norm.unnormalize(&mut x).expect("whole rows");
        assert!(x.iter().zip(&data).all(|(a, b)| (a - b).abs() < 1e-12));
    }

    #[test]
    fn survives_serde_and_names_bad_input() {
        let norm = MinMaxNormalizer::fit("action", &[1.0, 2.0, 3.0, 4.0], 2).expect("fits");
        let json = serde_json::to_string(&norm).expect("serialises");
        assert_eq!(
            serde_json::from_str::<MinMaxNormalizer>(&json).expect("parses"),
            norm
        );
        let err = MinMaxNormalizer::fit("action", &[1.0, f64::NAN], 2).expect_err("NaN");
        assert!(err.to_string().contains("row 0, column 1"), "{err}");
        let err = norm
            .clone()
            .normalize(&mut [1.0, 2.0, 3.0])
            .expect_err("ragged");
        assert!(err.to_string().contains("width 2"), "{err}");
    }
}
