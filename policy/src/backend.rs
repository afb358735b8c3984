//! The burn backend and device cgp trains and runs on.
//!
//! The default is burn's `flex` backend: pure-Rust CPU kernels, nothing downloaded at
//! build time. The Cargo features `cuda` and `wgpu` (of cgp-policy, forwarded by the `cgp`
//! package) add burn's CUDA and WGPU backends; [`device_by_name`] picks one at run time.

use burn::tensor::{Device, Tensor};

/// Errors of the backend self-test and device selection.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// A device name this build does not have.
    #[error("unknown or disabled device {name:?}; this build has: {}", available_devices().join(", "))]
    UnknownDevice {
        /// The name asked for.
        name: String,
    },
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

/// The device names this build accepts: `flex` always, `cuda` and `wgpu` with their
/// Cargo features.
pub fn available_devices() -> Vec<&'static str> {
    let mut names = vec!["flex"];
    if cfg!(feature = "cuda") {
        names.push("cuda");
    }
    if cfg!(feature = "wgpu") {
        names.push("wgpu");
    }
    names
}

/// The device called `name`: `flex` (CPU, the default), `cuda` (GPU 0) or `wgpu` (the
/// best adapter wgpu finds).
///
/// # Errors
/// [`BackendError::UnknownDevice`] listing the devices of this build.
pub fn device_by_name(name: &str) -> Result<Device, BackendError> {
    match name {
        "flex" | "cpu" => Ok(Device::flex()),
        #[cfg(feature = "cuda")]
        "cuda" => Ok(Device::cuda(0)),
        #[cfg(feature = "wgpu")]
        "wgpu" => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
        other => Err(BackendError::UnknownDevice {
            name: other.to_owned(),
        }),
    }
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
    fn devices_are_chosen_by_name_and_unknown_names_list_the_available_ones() {
        assert!(device_by_name("flex").is_ok());
        let err = device_by_name("tpu")
            .expect_err("no such device")
            .to_string();
        assert!(err.contains("\"tpu\"") && err.contains("flex"), "{err}");
    }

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
