//! Issue 10: the autonomous mode — correction from the precession angles, the mode machine,
//! the compact compensation — measured against the simulator's truth.

use nalgebra::SVector;
use nav_correction::model::platform::{ALPHA, BETA, DLAT, DLON, DVX, DVY, EX, EY, EZ, PSI};
use nav_correction::model::{transition, Discretisation, ErrorModel, FlightConditions, Platform11, PlatformParams};
use nav_correction::sim::ins_errors::truth_idx;
use nav_correction::sim::log::Record;
use nav_correction::sim::{Scenario, Simulator};

fn builtin(name: &str) -> Scenario {
    Scenario::builtin_or_file(name).unwrap()
}

/// The simulator's true INS errors (the full model (1.3.1)) follow the pipeline's `platform11`
/// to the precision the autonomous mode needs: angles propagated 600 s from the truth (drift
/// constant, μ = 0) agree with the truth to < 1 µrad. Velocity aiding never tested the
/// azimuth couplings this tightly.
#[test]
fn issue10_truth_follows_the_pipeline_model() {
    let sc = builtin("autonomous");
    let mut sim = Simulator::new(&sc, sc.seed, 600.0, 20.0).unwrap();
    let mut rows = Vec::new();
    let mut sink = |r: Record| {
        if let Record::Truth { nav, errors } = r {
            rows.push((nav, errors));
        }
        Ok(())
    };
    while sim.step(&mut sink).unwrap() {}
    let model = Platform11::new(PlatformParams { drift_markov_per_s: 0.0, ..Default::default() }).unwrap();
    let r = model.earth_radius_m();
    let to11 = |e: &nav_correction::sim::log::InsErrorLog| {
        let mut x = SVector::<f64, 11>::zeros();
        x[DVX] = e.x[truth_idx::DVX];
        x[DVY] = e.x[truth_idx::DVY];
        x[ALPHA] = e.x[truth_idx::ALPHA];
        x[BETA] = e.x[truth_idx::BETA];
        x[PSI] = e.x[truth_idx::PSI];
        x[DLAT] = e.x[truth_idx::DLAT];
        x[DLON] = e.x[truth_idx::DLON];
        x[EX] = e.drift_rps[0];
        x[EY] = e.drift_rps[1];
        x[EZ] = e.drift_rps[2];
        x
    };
    let mut x = to11(&rows[0].1);
    for w in rows.windows(2) {
        let (a, b) = (&w[0].0, &w[1].0);
        let mut c = FlightConditions::level(0.5 * (a.lat_rad + b.lat_rad), a.vel_enu_mps[0], a.vel_enu_mps[1], r);
        c.accel_east_mps2 = a.specific_force_enu_mps2[0];
        c.accel_north_mps2 = a.specific_force_enu_mps2[1];
        x = transition(&model.system_matrix(&c), b.t_s - a.t_s, Discretisation::Exact) * x;
        // the accelerometer bias is not a platform11 state: add it as the truth has it
        x[DVX] += w[1].1.accel_error_mps2[0] * (b.t_s - a.t_s);
        x[DVY] += w[1].1.accel_error_mps2[1] * (b.t_s - a.t_s);
    }
    let truth = to11(&rows.last().unwrap().1);
    let names = model.state_names();
    for i in [DVX, DVY, ALPHA, BETA, PSI] {
        eprintln!("{}: model {:+.6e}, truth {:+.6e}", names[i], x[i], truth[i]);
    }
    for i in [ALPHA, BETA, PSI] {
        assert!((x[i] - truth[i]).abs() < 1e-6, "{}: model {} vs truth {}", names[i], x[i], truth[i]);
    }
}
