//! Loading MJCF into an `MjModel`, with MuJoCo's complete error message.
//!
//! mujoco-rs hands `mj_loadXML` a 100-byte error buffer, which cuts MuJoCo's message
//! before the element and line it names. When a load fails, this module parses the same
//! input once more through the C API with a buffer large enough for the whole message.

use std::ffi::{CString, c_char, c_int};
use std::path::Path;

use mujoco_rs::mujoco_c::{mj_deleteModel, mj_loadXML};
use mujoco_rs::prelude::{MjModel, MjModelError};
use mujoco_rs::wrappers::mj_auxiliary::MjVfs;

use crate::error::SimError;

/// The label used for MJCF that came from a string rather than a file.
pub(crate) const STRING_SOURCE: &str = "<string>";
/// The VFS file name an MJCF string is stored under (as mujoco-rs does).
const STRING_FILE: &str = "model.xml";
/// Room for MuJoCo's longest messages (file name, element, line and the XML excerpt).
const FULL_ERROR_LEN: usize = 4096;

/// Loads an MJCF file.
pub(crate) fn load_file(path: &Path) -> Result<MjModel, SimError> {
    if !path.is_file() {
        return Err(SimError::MjcfNotFound {
            path: path.to_path_buf(),
        });
    }
    let source_name = path.display().to_string();
    MjModel::from_xml(path).map_err(|err| {
        let full = path.to_str().and_then(|p| full_error(p, None));
        malformed(&source_name, err, full)
    })
}

/// Loads MJCF from a string.
pub(crate) fn load_str(xml: &str) -> Result<MjModel, SimError> {
    MjModel::from_xml_string(xml).map_err(|err| {
        let mut vfs = MjVfs::new();
        let full = vfs
            .add_from_buffer(STRING_FILE, xml.as_bytes())
            .ok()
            .and_then(|()| full_error(STRING_FILE, Some(&vfs)));
        malformed(STRING_SOURCE, err, full)
    })
}

fn malformed(source_name: &str, err: MjModelError, full: Option<String>) -> SimError {
    let message = match (full, err) {
        (Some(full), _) if !full.trim().is_empty() => full,
        (_, MjModelError::LoadFailed(message)) => message,
        (_, other) => other.to_string(),
    };
    SimError::MalformedMjcf {
        source_name: source_name.to_owned(),
        message: message.trim_end().to_owned(),
    }
}

/// Parses `filename` (inside `vfs` when given) again and returns MuJoCo's whole error
/// message, or `None` if it unexpectedly loads.
fn full_error(filename: &str, vfs: Option<&MjVfs>) -> Option<String> {
    let filename = CString::new(filename).ok()?;
    let mut buffer: Vec<c_char> = vec![0; FULL_ERROR_LEN];
    let vfs_ptr = vfs.map_or(std::ptr::null(), |v| v.ffi() as *const _);
    let len = c_int::try_from(buffer.len()).ok()?;
    // SAFETY: `filename` is NUL-terminated, `vfs_ptr` is null or points at a live mjVFS,
    // and `buffer` holds `len` writable bytes that MuJoCo NUL-terminates.
    let model = unsafe { mj_loadXML(filename.as_ptr(), vfs_ptr, buffer.as_mut_ptr(), len) };
    if !model.is_null() {
        // SAFETY: `model` was just returned by mj_loadXML and is owned here.
        unsafe { mj_deleteModel(model) };
        return None;
    }
    let bytes: Vec<u8> = buffer
        .iter()
        .take_while(|&&c| c != 0)
        .map(|&c| c as u8)
        .collect();
    Some(String::from_utf8_lossy(&bytes).into_owned())
}
