//! # nav_correction
//!
//! Estimation of the errors of a gyro-stabilised-platform INS (velocity errors, platform tilt and
//! azimuth, gyro drifts, position errors) from external velocity (GNSS, Doppler/DISS) or the gyro
//! precession angles, after K. A. Neusypin and Pham Xuan Phang's monograph (see
//! `../shared/DIGEST.md` for the map of its equations and the typo resolutions used here).
//!
//! Everything in this library outside `ros` is synchronous, deterministic and free of middleware:
//! time is a value passed in, never a clock read. `cargo test --no-default-features` builds and
//! tests it alone.
//!
//! ## Layout
//!
//! - [`model`] — INS error models (`channel3`, `test4`, `platform8`, `platform10`, `platform11`) in SI units
//!   and their discretisation (first order, Taylor-4, exact matrix exponential).
//! - [`estimate`] — the one Joseph-form Kalman update ([`estimate::kalman`]), the noise adapters
//!   that plug into it (fixed Q/R, the seed's adaptive filter (3.1.30)–(3.1.32), Jazwinski
//!   (3.1.38)–(3.1.41)), the noise-agnostic moving-bank estimator, the overload-driven
//!   innovation window ([`estimate::window`]), the one registry ([`estimate::registry`]) and the
//!   live observability degree the node publishes ([`estimate::observability`]).
//! - `linalg` (crate-private) — the SVD with right singular vectors and the pseudo-inverse, below
//!   `estimate` and `analysis`.
//! - [`analysis`] — observability and controllability (ch. 4): rank tests, Cramer and modal
//!   criteria with numerical degrees, the numerical observability degree, stripped and
//!   covariance-based degrees, det S², reduced measurements and the scalar filter
//!   ([`analysis::scalar`]), the azimuth drift by reduced measurements and what any estimator can
//!   know about it ([`analysis::drift_information`]), LQR (`navc analyze`).
//! - [`evaluate`] — seeded Monte-Carlo evaluation of estimators against an oracle on simulated
//!   truth (`navc evaluate`), with its YAML config; the azimuth-drift flight experiment and its
//!   information bound ([`evaluate::azimuth_drift`], [`evaluate::azimuth_bound`],
//!   `navc analyze azimuth-drift [--bound]`).
//! - [`sim`] — the platform simulator: scenarios, trajectory, true INS errors by the full model
//!   (1.3.1), gyro precession angles (2.2.1), platform vibration (3.2), DISS/GNSS sensors and the
//!   versioned JSON Lines log (`navc simulate`).
//! - [`measure`] — the typed inputs below everything (INS, GNSS velocity and fix, DISS,
//!   precession angles) and the INS physical bounds; the simulator, the log, the pipeline and the
//!   ROS conversion all use them.
//! - [`aid`] — aiding sources, one module each (GNSS velocity, DISS, GNSS fix, the precession
//!   angles' autonomous source), identified by [`aid::AidId`]: validation, measurement of any
//!   dimension on `platform11`, the nested `gate:` (chi-square gate, lock-out recovery),
//!   covariance floors, and the per-source status that only the source's slot writes.
//! - [`forecast`] — outage bridging: the multi-row GMDH with external criteria, selection
//!   intensity, the selection-differential stop and trend reservation ([`forecast::gmdh`]),
//!   fitted to the residual of the filter model's free motion and built off the hot path.
//! - [`fusion`] — the per-message pipeline shared by the ROS node and `navc replay`, in
//!   single-purpose parts owned by a short orchestrator: the stamp-ordered buffer
//!   ([`fusion::buffer`]), the time base ([`fusion::timebase`]), the output predictor
//!   ([`fusion::output`]), the mode machine with its typed reason ([`fusion::mode`]), the
//!   precession feed ([`fusion::precession`]), the drift compensation ([`fusion::compensation`])
//!   and the outage forecaster's hooks ([`fusion::bridging`]); every input gets a typed
//!   [`fusion::Verdict`].
//! - [`lifecycle`] — the REP-2006 managed-node state machine (rcl_lifecycle's states, transitions
//!   and callback outcomes), pure; the node serves it as `lifecycle_msgs` services.
//! - [`wire`] — ROS 2 message structs in `.msg` field order (ours and the standard ones used) and
//!   their conversion to and from the pipeline's types; pure, so bags are read and written without
//!   middleware.
//! - [`params`] — the nodes' parameters, pure: ROS 2 parameter files and `-p name:=value`
//!   ([`params::file`]), the typed settings of both nodes with every key's default and unit
//!   ([`params::settings`]), the QoS override keys ([`params::qos`]), and what `navc replay` /
//!   `navc simulate` make of a node's own file or the shorthand ([`params::offline`]).
//! - [`report`] — a flight as its ROS messages tell it (replay outputs, received messages, bags):
//!   matching by stamp, the error, NIS and mode statistics, decimation for drawing, and (feature
//!   `plot`) the self-contained HTML report of `navc plot`.
//! - [`bag`] (feature `bag`) — rosbag2 MCAP bags read and written without middleware.
//! - `ros` (feature `ros`) — QoS profiles, the two
//!   nodes (`nav_node/`: endpoints, inputs, health, publish, params; `sim_node`), and in `rcl/`
//!   what rcl gives an rclcpp node (`--ros-args`, parameter values and services, the
//!   loopback-pinned context).
//! - [`stats`] — chi-square quantiles and small statistics helpers.
//! - [`config`] — the one configuration error ([`config::ConfigError`]: key path and why).
//! - [`yaml`] — YAML parsing with key-path errors, shared by every config reader.
//! - `src/bin/navc/` — the CLI (`evaluate`, `simulate`, `replay`, `plot`, `analyze`, `bench`).

// `!(x > y)` is how this crate says "not greater, or NaN": the NaN-aware form is the point.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod aid;
pub mod analysis;
#[cfg(feature = "bag")]
pub mod bag;
pub mod config;
pub mod estimate;
pub mod evaluate;
pub mod forecast;
pub mod fusion;
pub mod lifecycle;
mod linalg;
pub mod measure;
pub mod model;
pub mod params;
pub mod report;
#[cfg(feature = "ros")]
pub mod ros;
pub mod sim;
pub mod stats;
pub mod wire;
pub mod yaml;
