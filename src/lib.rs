//! The `cgp` package: the command line that ties the env, tasks and policy crates
//! together. Only this package sees both cgp-tasks and cgp-policy.

pub mod bench;
pub mod bench_dataset;
pub mod bench_eval;
pub mod bench_policy;
pub mod bench_sensors;
pub mod choices;
pub mod cli;
pub mod collect;
pub mod dataset_io;
pub mod demo;
pub mod doctor;
pub mod eval;
pub mod eval_cmd;
pub mod export;
pub mod export_lerobot;
pub mod info;
pub mod mp4;
pub mod plot;
pub mod plot_cmd;
pub mod pool;
pub mod record;
pub mod replay;
pub mod robots;
pub mod sensors;
pub mod stats;
pub mod tasks_cmd;
pub mod threads;
pub mod train_cmd;
pub mod video;
pub mod viz;
pub mod viz_eval;
