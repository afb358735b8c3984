//! The `cgp` package: the command line that ties the env, tasks and policy crates
//! together. Only this package sees both cgp-tasks and cgp-policy.

pub mod bench;
pub mod cli;
pub mod demo;
pub mod doctor;
pub mod robots;
