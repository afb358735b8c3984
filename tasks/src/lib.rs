//! cgp-tasks: the manipulation tasks of cgp (the Task trait, the task registry, the
//! five tasks with their randomisation, success checks and scripted demonstrators).
//!
//! It depends on cgp-env only; policies never see this crate, so N tasks and M methods
//! cost N + M code. The tasks themselves land with the tasks issues; for now the crate
//! re-exports the env layer that they build on.

pub use cgp_env as env;
