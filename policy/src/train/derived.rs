//! The arrays CGP derives from a dataset once its VAE is trained:
//!
//! - every frame's latent mean h = E(u) and, for taxel arrays, its reconstruction G(h)
//!   ([`encode_all`]), computed with the frozen VAE outside autodiff;
//! - the mapping's training pairs: row t gives the input (x_{t+1}, u_{t+1}) and the label
//!   a_t, as the residual Δ = x_{t+1} ⊖ a_t (or a_t itself for the absolute ablation) of
//!   [`crate::residual`]; the last row of an episode has no successor and gives no pair
//!   ([`mapping_pairs`]);
//! - the diffused trajectory Y: row t holds [x_{t+1}, h_{t+1}] (normalised), the last row
//!   of an episode repeating itself ([`next_rows`]), so a window of Y lines up with the
//!   baselines' action window and M_φ(Y_t) is the target sent at row t.

use std::collections::BTreeMap;

use burn::tensor::{Device, Tensor, TensorData};

use super::prepare::{self, PrepareError, TACTILE};
use super::sampler::{Column, ReplayArray, ReplayData};
use crate::mapping::MappingOutput;
use crate::methods::cgp::TactileVae;
use crate::normalizer::MinMaxNormalizer;
use crate::residual::residual_from;

/// Frames encoded per forward pass.
const CHUNK: usize = 128;

/// The VAE's view of every frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoded {
    /// `[N · M]` latent means.
    pub latents: Vec<f32>,
    /// `[N · taxels · 3]` reconstructions G(E(u)) (taxel arrays only).
    pub recon: Option<Vec<f32>>,
    /// M.
    pub latent_dim: usize,
}

fn floats<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, PrepareError> {
    t.into_data()
        .try_to_vec::<f32>()
        .map_err(|e| PrepareError::Shape {
            key: TACTILE.into(),
            reason: format!("cannot read the VAE output back: {e:?}"),
        })
}

/// Encodes every frame of `data`'s (normalised) `tactile` with the frozen `vae` (give it
/// a `valid()` copy and a plain device).
///
/// # Errors
/// [`PrepareError`] for tactile of the wrong kind or shape.
pub fn encode_all(
    vae: &TactileVae,
    data: &ReplayData,
    device: &Device,
) -> Result<Encoded, PrepareError> {
    let array = data.array(TACTILE)?;
    let n = data.episode_ends().last().copied().unwrap_or(0);
    let row = array.row_len();
    let mut latents = Vec::new();
    let mut recon = Vec::new();
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let rows = end - start;
        match (vae, &array.data, array.row_shape.as_slice()) {
            (TactileVae::Array(v), Column::F32(x), &[taxels, c]) => {
                let x = Tensor::<3>::from_data(
                    TensorData::new(x[start * row..end * row].to_vec(), [rows, taxels, c]),
                    device,
                );
                let h = v.encode_mean(x);
                latents.extend(floats(h.clone())?);
                recon.extend(floats(v.decode(h))?);
            }
            (TactileVae::Image(v), Column::U8(x), &[sensors, s, _, 3]) => {
                let frames =
                    prepare::digit_frames(&x[start * row..end * row], rows, sensors, s, device)?;
                latents.extend(floats(v.encode_mean(frames))?);
            }
            _ => {
                return Err(PrepareError::Shape {
                    key: TACTILE.into(),
                    reason: format!("rows of shape {:?} do not fit the VAE", array.row_shape),
                });
            }
        }
    }
    Ok(Encoded {
        latent_dim: vae.latent_dim(),
        recon: matches!(vae, TactileVae::Array(_)).then_some(recon),
        latents,
    })
}

/// Row r ↦ row r + 1 within its episode (the last row of an episode ↦ itself).
pub fn next_rows(ends: &[usize], values: &[f32], width: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(values.len());
    let mut start = 0;
    for &end in ends {
        for r in start..end {
            let next = if r + 1 < end { r + 1 } else { r };
            out.extend_from_slice(&values[next * width..(next + 1) * width]);
        }
        start = end;
    }
    out
}

/// Concatenates two row-aligned buffers row by row.
pub fn concat_rows(a: &[f32], wa: usize, b: &[f32], wb: usize) -> Vec<f32> {
    let n = a.len() / wa.max(1);
    let mut out = Vec::with_capacity(n * (wa + wb));
    for r in 0..n {
        out.extend_from_slice(&a[r * wa..(r + 1) * wa]);
        out.extend_from_slice(&b[r * wb..(r + 1) * wb]);
    }
    out
}

/// The inputs of the mapping's training pairs.
#[derive(Debug, Clone, Copy)]
pub struct PairSource<'a> {
    /// Episode ends of the dataset.
    pub ends: &'a [usize],
    /// Raw states x `[N · (7 + n_h)]`.
    pub state: &'a [f32],
    /// Raw targets a `[N · (9 + n_h)]`.
    pub target: &'a [f32],
    /// Normalised states.
    pub state_normalized: &'a [f32],
    /// The mapping's tactile input per frame (reconstructed arrays or latents).
    pub tactile: &'a [f32],
    /// Shape of one tactile row.
    pub tactile_shape: &'a [usize],
    /// Hand joints.
    pub n_hand: usize,
}

/// Builds the mapping's pairs `m_state`, `m_tactile` (inputs, from row t + 1) and
/// `m_label` (from row t), and the normaliser fitted on the labels.
///
/// # Errors
/// [`PrepareError`] for states or targets that do not decode, or non-finite labels.
pub fn mapping_pairs(
    src: PairSource<'_>,
    output: MappingOutput,
) -> Result<(ReplayData, MinMaxNormalizer), PrepareError> {
    let sd = 7 + src.n_hand;
    let ad = 9 + src.n_hand;
    let tw: usize = src.tactile_shape.iter().product();
    let (mut states, mut tactile, mut labels, mut ends) = (vec![], vec![], vec![], vec![]);
    let mut start = 0;
    for &end in src.ends {
        for r in start..end.saturating_sub(1) {
            let x_next = &src.state[(r + 1) * sd..(r + 2) * sd];
            let a = &src.target[r * ad..(r + 1) * ad];
            let label = match output {
                MappingOutput::Residual => residual_from(x_next, a, src.n_hand),
                MappingOutput::Absolute => Ok(a.to_vec()),
            }
            .map_err(|e| PrepareError::Shape {
                key: prepare::TARGET.into(),
                reason: format!("row {r}: {e}"),
            })?;
            labels.extend(label);
            states.extend_from_slice(&src.state_normalized[(r + 1) * sd..(r + 2) * sd]);
            tactile.extend_from_slice(&src.tactile[(r + 1) * tw..(r + 2) * tw]);
        }
        ends.push(ends.last().copied().unwrap_or(0) + end.saturating_sub(start + 1));
        start = end;
    }
    let width = labels.len() / ends.last().copied().unwrap_or(0).max(1);
    let norm = prepare::fit("mapping_label", &labels, width.max(1))?;
    prepare::apply(&norm, &mut labels)?;
    let mut arrays = BTreeMap::new();
    for (key, shape, data) in [
        ("m_state", vec![sd], states),
        ("m_tactile", src.tactile_shape.to_vec(), tactile),
        ("m_label", vec![width], labels),
    ] {
        arrays.insert(
            key.to_owned(),
            ReplayArray {
                row_shape: shape,
                data: Column::F32(data),
            },
        );
    }
    Ok((ReplayData::from_arrays(ends, arrays)?, norm))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn next_rows_stay_inside_episodes() {
        let values: Vec<f32> = (0..5).map(|v| v as f32).collect();
        assert_eq!(
            next_rows(&[3, 5], &values, 1),
            vec![1.0, 2.0, 2.0, 4.0, 4.0]
        );
        assert_eq!(
            concat_rows(&[1.0, 2.0], 1, &[3.0, 4.0, 5.0, 6.0], 2),
            vec![1.0, 3.0, 4.0, 2.0, 5.0, 6.0]
        );
    }

    #[test]
    fn pairs_take_the_next_state_and_this_target_and_skip_episode_ends() {
        let n_hand = 1;
        // three rows in one episode, two in the next; identity rotation everywhere
        let state_row = |p: f32| vec![p, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.5 * p];
        let target_row = |p: f32| vec![p + 0.1, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, p];
        let ps = [0.0, 1.0, 2.0, 10.0, 11.0];
        let state: Vec<f32> = ps.iter().flat_map(|&p| state_row(p)).collect();
        let target: Vec<f32> = ps.iter().flat_map(|&p| target_row(p)).collect();
        let tactile: Vec<f32> = ps.to_vec();
        let (data, norm) = mapping_pairs(
            PairSource {
                ends: &[3, 5],
                state: &state,
                target: &target,
                state_normalized: &state,
                tactile: &tactile,
                tactile_shape: &[1],
                n_hand,
            },
            MappingOutput::Residual,
        )
        .expect("pairs");
        assert_eq!(data.episode_ends(), &[2, 3]);
        let Column::F32(t) = &data.array("m_tactile").expect("key").data else {
            panic!("f32")
        };
        assert_eq!(t, &vec![1.0, 2.0, 11.0], "inputs come from row t + 1");
        let Column::F32(l) = &data.array("m_label").expect("key").data else {
            panic!("f32")
        };
        let mut l = l.clone();
        prepare::unapply(&norm, &mut l).expect("fits");
        // Δp_x = (p_t + 0.1) − p_{t+1} = −0.9 for every pair
        for pair in l.chunks(7) {
            assert!((pair[0] + 0.9).abs() < 1e-5, "{pair:?}");
        }
    }
}
