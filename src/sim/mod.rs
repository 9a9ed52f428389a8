//! Platform simulator: scenario files ([`scenario`]), the trajectory ([`trajectory`]), the true
//! INS errors by the full model (1.3.1) ([`ins_errors`]), the gyros' precession angles (2.2.1)
//! ([`gyro`]), platform vibration (3.2) ([`vibration`]), DISS/GNSS sensors ([`sensors`]), the loop
//! that ties them ([`simulator`]) and the versioned JSON Lines log with its reader ([`log`]).
//!
//! Physics first: every accuracy claim above this module rests on the error propagation being
//! right, so its tests reproduce the closed forms (Schuler period, the constant-drift path error
//! (3.2.7), the accelerometer-bias oscillation, the coordinated-turn load factor) and check that
//! the integration does not grow over 10 h.

pub mod gyro;
pub mod ins_errors;
pub mod log;
pub mod scenario;
pub mod sensors;
pub mod simulator;
pub mod trajectory;
pub mod vibration;

pub use ins_errors::{InsErrorParams, InsErrorState, InsErrors, KinematicSample};
pub use scenario::Scenario;
pub use simulator::Simulator;
pub use trajectory::{Segment, StartSpec, Trajectory, TruthSample};
