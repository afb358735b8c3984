//! How much of a dataset's touching its tactile stream saw, from `data/contact_force_n`
//! (the contact account, `cgp_env::tactile::account`) and `data/tactile`: what `cgp info`
//! and the collection summary print.
//!
//! - `sensed_fraction`: Σ of the sensing columns (`sensed_n`, or the domes') over Σ of
//!   the object columns (all but `surroundings_n`), over all stored steps: the share of
//!   the hand–object contact force that reached the skin (or the domes).
//! - `surroundings_fraction`: Σ `surroundings_n` over Σ of every column: the share of the
//!   robot's contact force that went into the table.
//! - `steps_in_contact`: the share of steps whose object columns sum to at least
//!   [`CONTACT_FORCE_N`], as MuJoCo sees the hand–object contacts; `steps_sensed`: the
//!   share whose sensing columns do (so never more than `steps_in_contact`).
//! - `taxels_ever_lit` (taxel arrays): taxels whose normal force reached
//!   [`TAXEL_LIT_N`] at some stored step.
//!
//! A dataset collected before the account existed has no `contact_force_n`: its figures
//! are `None`, never zeros.

use anyhow::Context;
use cgp_data::{ArrayData, Dataset};
use serde::{Deserialize, Serialize};

use crate::eval::metrics::CONTACT_FORCE_N;

/// A taxel whose normal force reaches this counts as lit, N.
pub const TAXEL_LIT_N: f64 = 0.05;

/// Rows read at a time.
const ROWS_PER_READ: usize = 512;

/// A dataset's contact figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactStats {
    /// The account's columns.
    pub columns: Vec<String>,
    /// Each column's force summed over the stored steps, N.
    pub force_n: Vec<f64>,
    /// Sensed share of the hand–object contact force.
    pub sensed_fraction: Option<f64>,
    /// The surroundings' share of all the robot's contact force (`None` for an account
    /// without that column).
    pub surroundings_fraction: Option<f64>,
    /// Share of steps in contact (MuJoCo's view).
    pub steps_in_contact: f64,
    /// Share of steps the tactile sensor registers contact.
    pub steps_sensed: f64,
    /// Taxels ever lit (taxel arrays only).
    pub taxels_ever_lit: Option<usize>,
}

impl ContactStats {
    /// One line for a person: the sensed share, the steps in contact both ways, and the
    /// taxels ever lit.
    pub fn line(&self) -> String {
        format!(
            "{} of the hand–object contact force sensed{}; in contact with an object on \
             {:.1} % of steps (MuJoCo), sensed on {:.1} %{}",
            self.sensed_fraction
                .map_or("none".to_owned(), |f| format!("{:.1} %", 100.0 * f)),
            self.surroundings_fraction
                .map_or(String::new(), |f| format!(
                    " ({:.1} % of all the robot's contact force is on the surroundings)",
                    100.0 * f
                )),
            100.0 * self.steps_in_contact,
            100.0 * self.steps_sensed,
            self.taxels_ever_lit
                .map_or(String::new(), |n| format!("; {n} taxels ever lit")),
        )
    }
}

/// The contact figures of `ds`; `None` for a dataset without `data/contact_force_n`.
///
/// # Errors
/// An array that cannot be read, or a layout attribute that does not match the array.
pub fn contact_stats(ds: &Dataset) -> anyhow::Result<Option<ContactStats>> {
    if !ds.keys().iter().any(|k| k == cgp_data::CONTACT_FORCE) {
        return Ok(None);
    }
    let columns: Vec<String> = ds
        .attrs()
        .get(cgp_data::CONTACT_FORCE_LAYOUT_ATTR)
        .and_then(|v| v.as_array())
        .context("contact_force_n without its contact_force_layout attribute")?
        .iter()
        .map(|f| f["name"].as_str().unwrap_or("?").to_owned())
        .collect();
    let width = ds.array_info(cgp_data::CONTACT_FORCE)?.shape[1];
    anyhow::ensure!(
        width == columns.len(),
        "contact_force_n has {width} columns, its layout names {}",
        columns.len()
    );
    let sensing: Vec<bool> = columns
        .iter()
        .map(|c| cgp_env::tactile::account::is_sensing(c))
        .collect();
    let object: Vec<bool> = columns
        .iter()
        .map(|c| !cgp_env::tactile::account::is_surroundings(c))
        .collect();
    let taxels = match ds.array_info(cgp_data::TACTILE) {
        Ok(info) if info.dtype == cgp_data::DType::F32 => Some(info.shape[1]),
        _ => None,
    };
    let (mut force_n, mut in_contact, mut sensed) = (vec![0.0; width], 0usize, 0usize);
    let mut lit = vec![false; taxels.unwrap_or(0)];
    let n = ds.num_steps();
    for start in (0..n).step_by(ROWS_PER_READ) {
        let rows = start..(start + ROWS_PER_READ).min(n);
        let account = f32s(ds.read_rows(cgp_data::CONTACT_FORCE, rows.clone())?)?;
        let tactile = match taxels {
            Some(_) => Some(f32s(ds.read_rows(cgp_data::TACTILE, rows.clone())?)?),
            None => None,
        };
        for (r, row) in account.chunks_exact(width).enumerate() {
            let (mut on_objects, mut felt) = (0.0, 0.0);
            for (k, &v) in row.iter().enumerate() {
                force_n[k] += f64::from(v);
                if object[k] {
                    on_objects += f64::from(v);
                }
                if sensing[k] {
                    felt += f64::from(v);
                }
            }
            in_contact += usize::from(on_objects >= CONTACT_FORCE_N);
            sensed += usize::from(felt >= CONTACT_FORCE_N);
            if let (Some(u), Some(t)) = (&tactile, taxels) {
                let step = &u[r * t * 3..(r + 1) * t * 3];
                for (i, f) in step.chunks_exact(3).enumerate() {
                    lit[i] |= f64::from(f[0]) >= TAXEL_LIT_N;
                }
            }
        }
    }
    let sum_where = |mask: &[bool]| -> f64 {
        force_n
            .iter()
            .zip(mask)
            .filter(|(_, m)| **m)
            .map(|(f, _)| f)
            .sum()
    };
    let (total, on_objects, felt) = (
        force_n.iter().sum::<f64>(),
        sum_where(&object),
        sum_where(&sensing),
    );
    let has_surroundings = object.iter().any(|o| !o);
    let share = |k: usize| k as f64 / n.max(1) as f64;
    Ok(Some(ContactStats {
        columns,
        force_n,
        sensed_fraction: (on_objects > 0.0).then(|| felt / on_objects),
        surroundings_fraction: (has_surroundings && total > 0.0)
            .then(|| (total - on_objects) / total),
        steps_in_contact: share(in_contact),
        steps_sensed: share(sensed),
        taxels_ever_lit: taxels.map(|_| lit.iter().filter(|l| **l).count()),
    }))
}

fn f32s(data: ArrayData) -> anyhow::Result<Vec<f32>> {
    match data {
        ArrayData::F32(v) => Ok(v),
        _ => anyhow::bail!("contact_force_n and a taxel array's tactile are f32"),
    }
}
