//! The Rust integration tests, one binary (ripgrep's layout): each file a module. Why: fifteen test
//! binaries each compiled the crate's generic code again at O3 and linked it with debug info, twice
//! (core-only and full features) — two of them alone took 2.5 min to rebuild. Run one module with
//! `cargo test --release --test integration <module>::` (e.g. `outage_bridging::`).

mod analysis_lqr;
mod analysis_observability;
mod analyze_cli;
mod autonomous;
mod autonomous_mc;
mod azimuth_bound;
mod bag_read;
mod change_indication;
mod common;
mod conditioned_estimators;
mod estimator_switch;
mod evaluate_config;
mod evaluate_targets;
mod kalman_closed_form;
mod layering;
mod msg_definitions;
mod node_help;
mod outage_bridging;
mod params_file;
mod plot_report;
mod proptest_estimators;
mod reduced_measurements;
mod regression;
mod replay;
mod simulate;
mod time_and_sensor_faults;
