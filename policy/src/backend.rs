//! The burn backend and device cgp trains and runs on.
//!
//! The default is burn's `flex` backend: pure-Rust CPU kernels, nothing downloaded at
//! build time. GPU builds (`cuda`, `wgpu`) arrive with the policy stack as Cargo features.

use burn::tensor::{Device, Tensor};

/// Errors of the backend self-test.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// The backend returned data that could not be read back.
    #[error("burn backend {backend}: cannot read back tensor data: {reason}")]
    ReadBack {
        /// The backend's name.
        backend: &'static str,
        /// What burn said.
        reason: String,
    },
    /// The backend computed a wrong result.
    #[error("burn backend {backend}: 2x2 matmul self-test gave {got:?}, expected {expected:?}")]
    WrongResult {
        /// The backend's name.
        backend: &'static str,
        /// What came back.
        got: Vec<f32>,
        /// What should have come back.
        expected: Vec<f32>,
    },
}

/// The backend's short name.
pub fn backend_name() -> &'static str {
    "flex"
}

/// The device models are created on by default.
pub fn default_device() -> Device {
    Device::flex()
}

/// The default device, as burn prints it.
pub fn device_name() -> String {
    format!("{:?}", default_device())
}

/// Runs a 2x2 matmul on the default device and checks the result exactly.
///
/// # Errors
/// [`BackendError`] naming the backend, when the result cannot be read back or is wrong.
pub fn self_test() -> Result<(), BackendError> {
    let device = default_device();
    let a = Tensor::<2>::from_floats([[1.0, 2.0], [3.0, 4.0]], &device);
    let product = a.clone().matmul(a);
    let got: Vec<f32> = product
        .into_data()
        .try_to_vec()
        .map_err(|e| BackendError::ReadBack {
            backend: backend_name(),
            reason: format!("{e:?}"),
        })?;
    let expected = vec![7.0, 10.0, 15.0, 22.0];
    if got == expected {
        Ok(())
    } else {
        Err(BackendError::WrongResult {
            backend: backend_name(),
            got,
            expected,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn self_test_passes_on_the_default_device() {
        assert!(self_test().is_ok(), "{:?}", self_test());
        assert!(
            device_name().to_lowercase().contains("flex"),
            "{}",
            device_name()
        );
    }
}
