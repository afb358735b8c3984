//! cgp demo datasets: diffusion_policy's `ReplayBuffer` layout as a Zarr v3 group.
//!
//! # Layout
//! ```text
//! PATH/zarr.json              root group; attributes = caller's JSON object
//!                             + "format", "format_version", "schema"
//! PATH/data/<key>             per-step arrays, axis 0 = step, concatenated over episodes
//! PATH/meta/episode_ends      int64 [E], cumulative steps: episode k is rows ends[k-1]..ends[k]
//! PATH/meta/<key>             optional per-episode arrays declared in the schema
//! ```
//! Arrays are chunked along axis 0 only (`chunk_steps` rows, full extent on the other axes)
//! and compressed with the `zstd` codec ([`ChunkCodec::DEFAULT`]; `gzip` on request, and
//! datasets written with it before still open), which Python `zarr` 3 reads out of the box.
//!
//! # Atomic append
//! [`DatasetWriter::append_episode`] writes every `data/` array's new rows, then the other
//! `meta/` arrays, and `meta/episode_ends` last: its metadata is the commit point. Every file
//! is replaced by write-to-temp + `rename` ([`store::AtomicFsStore`]). On
//! [`DatasetWriter::resume`], arrays longer than the committed length (an interrupted append)
//! are truncated back, so the next append neither loses nor duplicates an episode.
//!
//! # Reading
//! [`Dataset::open`] validates the whole layout (all arrays present with the recorded dtype
//! and shape, lengths agree with `episode_ends`, every chunk in the extent has a file) and
//! every read decodes chunk by chunk, so a corrupt dataset is an error naming the array and
//! chunk, never zeros.

mod episode;
mod error;
mod export_zarr2;
mod layout;
mod reader;
mod schema;
pub mod store;
mod writer;
mod zarr_io;

pub use episode::{ArrayData, Episode};
pub use error::{Error, Result};
pub use export_zarr2::{
    LOW_DIM_CHUNK_ELEMENTS, ZARR2_ACTION, ZARR2_EYE_IN_HAND_IMAGE, ZARR2_TIMESTAMP, Zarr2Summary,
    export_zarr2, stage_export,
};
pub use layout::RESERVED_ATTRS;
pub use reader::{ArrayInfo, Dataset};
pub use schema::{ArraySpec, DType, DatasetSchema};
pub use writer::DatasetWriter;
pub use zarr_io::ChunkCodec;

/// Value of the root attribute `format`.
pub const FORMAT: &str = "cgp-replay-buffer";
/// Value of the root attribute `format_version`; bumped on an incompatible layout change.
pub const FORMAT_VERSION: u64 = 1;

/// `meta/episode_ends`: cumulative step counts (always present, written by the crate).
pub const EPISODE_ENDS: &str = "episode_ends";

/// Standard `data/` key: robot state, f32 `[N, 27]`.
pub const STATE: &str = "state";
/// Standard `data/` key: controller target (the action), f32 `[N, 29]`.
pub const TARGET: &str = "target";
/// Standard `data/` key: tactile, f32 `[N, 748, 3]` or u8 `[N, 4, 72, 72, 3]`.
pub const TACTILE: &str = "tactile";
/// Standard `data/` key: the task's object features, f32 `[N, D_obj]` (their named layout
/// is the root attribute [`OBJECT_STATE_LAYOUT_ATTR`]).
pub const OBJECT_STATE: &str = "object_state";
/// Root attribute: the layout of `data/object_state`, `[{name, start, end}, ..]`.
pub const OBJECT_STATE_LAYOUT_ATTR: &str = "object_state_layout";
/// Standard `data/` key: where the robot's contact force went at each step, f32 N
/// `[N, K]` (sensed / unsensed / bare for a taxel array, each dome and the rest for
/// Digit360s; the named columns are the root attribute [`CONTACT_FORCE_LAYOUT_ATTR`]).
pub const CONTACT_FORCE: &str = "contact_force_n";
/// Root attribute: the layout of `data/contact_force_n`, `[{name, start, end}, ..]`.
pub const CONTACT_FORCE_LAYOUT_ATTR: &str = "contact_force_layout";
/// Suffix of every camera key: camera `name` is stored under `data/<name>_image`.
pub const IMAGE_SUFFIX: &str = "_image";
/// Standard `data/` key: third-person camera, u8 `[N, H, W, 3]`.
pub const AGENTVIEW_IMAGE: &str = "agentview_image";
/// Standard `data/` key: wrist camera, u8 `[N, H, W, 3]`.
pub const WRISTVIEW_IMAGE: &str = "wristview_image";

/// The `data/` key of camera `name` (`agentview` → `agentview_image`).
pub fn camera_key(name: &str) -> String {
    format!("{name}{IMAGE_SUFFIX}")
}

/// The camera of a `data/` key, if it is a camera key (`wristview_image` → `wristview`).
pub fn camera_of_key(key: &str) -> Option<&str> {
    key.strip_suffix(IMAGE_SUFFIX)
}
/// Standard `data/` key: simulation time in seconds, f64 `[N]`.
pub const TIME: &str = "time";
/// Standard `meta/` key: the episode's seed, u64 `[E]`.
pub const EPISODE_SEED: &str = "episode_seed";
/// Standard `meta/` key: the attempt index of the episode, i64 `[E]`.
pub const ATTEMPT_INDEX: &str = "attempt_index";
