//! Change indication (after PX4 EKF2's `change_indication/*.csv`): the corrected navigation and
//! its σ at 1 Hz for fixed replays, committed in `tests/change_indication/`, compared exactly. Any
//! numeric change to the pipeline, the models or the simulator shows up here — and in review, as
//! a diff of the CSV.
//!
//! Regenerate after an intended change (and read the diff): `scripts/change_indication.sh`
//! (= `NAVC_BLESS=1 cargo test --release --test change_indication`).

use nav_correction::fusion::{Input, Output, Pipeline, PipelineConfig};
use nav_correction::sim::log::Record;
use nav_correction::sim::{Scenario, Simulator};
use std::fmt::Write;

fn csv(scenario: &str, duration_s: f64, cfg: PipelineConfig) -> String {
    let sc = Scenario::builtin_or_file(scenario).unwrap();
    let mut sim = Simulator::new(&sc, sc.seed, duration_s, 20.0).unwrap();
    let mut p = Pipeline::new(cfg).unwrap();
    let mut out = String::from(
        "t_s,mode,lat_rad,lon_rad,alt_m,vel_e_mps,vel_n_mps,vel_u_mps,sd_vel_e_mps,sd_vel_n_mps,sd_pos_e_m,sd_pos_n_m,sd_yaw_rad\n",
    );
    let row = |o: &Output, out: &mut String| {
        if let Output::Corrected(c) = o {
            // 1 Hz: the INS samples on whole seconds (20 Hz stamps are exact multiples of 0.05)
            if (c.t_s - c.t_s.round()).abs() < 1e-9 {
                let _ = writeln!(
                    out,
                    "{:.0},{},{:.12e},{:.12e},{:.6e},{:.9e},{:.9e},{:.9e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
                    c.t_s,
                    c.mode.name(),
                    c.lat_rad,
                    c.lon_rad,
                    c.alt_m,
                    c.vel_enu_mps[0],
                    c.vel_enu_mps[1],
                    c.vel_enu_mps[2],
                    c.vel_std_mps[0],
                    c.vel_std_mps[1],
                    c.pos_std_m[0],
                    c.pos_std_m[1],
                    c.att_std_rad[2]
                );
            }
        }
    };
    let mut sink = |r: Record| {
        if let Some(i @ (Input::Ins(_) | Input::GnssVelocity(_) | Input::Diss(_) | Input::GnssFix(_))) = r.input() {
            for o in p.push(i).outputs {
                row(&o, &mut out);
            }
        }
        Ok(())
    };
    while sim.step(&mut sink).unwrap() {}
    out
}

fn check(name: &str, text: String) {
    let path = format!("{}/tests/change_indication/{name}.csv", env!("CARGO_MANIFEST_DIR"));
    if std::env::var_os("NAVC_BLESS").is_some() {
        std::fs::write(&path, &text).unwrap();
        eprintln!("wrote {path}");
        return;
    }
    let committed =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e} (generate it with scripts/change_indication.sh)"));
    if committed != text {
        let (a, b): (Vec<&str>, Vec<&str>) = (committed.lines().collect(), text.lines().collect());
        let k = a.iter().zip(&b).position(|(x, y)| x != y).unwrap_or(a.len().min(b.len()));
        panic!(
            "{path} changed ({} vs {} rows); first difference at row {k}:\n committed: {}\n now:       {}\n\
             If the change is intended, regenerate with scripts/change_indication.sh and commit the diff.",
            a.len(),
            b.len(),
            a.get(k).unwrap_or(&"<none>"),
            b.get(k).unwrap_or(&"<none>")
        );
    }
}

#[test]
fn manoeuvres_with_gnss_and_diss_match_the_committed_csv() {
    check("manoeuvres_600s", csv("manoeuvres", 600.0, PipelineConfig::default()));
}

#[test]
fn doppler_only_matches_the_committed_csv() {
    check("doppler_only_600s", csv("doppler_only", 600.0, PipelineConfig::default()));
}
