//! Platform simulator (issue 3, in progress): the true INS errors, the trajectory and the
//! gyros' precession angles so far; DISS/GNSS sensors, scenarios and the `navc simulate` log
//! come next.
//!
//! Physics first: every accuracy claim above this module rests on the error propagation being
//! right, so its tests reproduce the closed forms (Schuler period, the constant-drift path error
//! (3.2.7), the accelerometer-bias oscillation, the coordinated-turn load factor) and check that
//! the integration does not grow over 10 h.

pub mod gyro;
pub mod ins_errors;
pub mod sensors;
pub mod trajectory;
pub mod vibration;

pub use ins_errors::{InsErrorParams, InsErrorState, InsErrors, KinematicSample};
pub use trajectory::{Segment, StartSpec, Trajectory, TruthSample};
