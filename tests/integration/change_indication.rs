//! Change indication (after PX4 EKF2's `change_indication/*.csv`): the corrected navigation and
//! its σ at 1 Hz for fixed replays, committed in `tests/change_indication/`, compared exactly. Any
//! numeric change to the pipeline, the models or the simulator shows up here — and in review, as
//! a diff of the CSV.
//!
//! Regenerate after an intended change (and read the diff): `scripts/change_indication.sh`
//! (= `NAVC_BLESS=1 cargo test --release --test integration change_indication::`). The golden
//! bag `tests/golden/dateline_outage_300s/` is input, not output: it is never regenerated.

use nav_correction::fusion::{Input, Output, Pipeline, PipelineConfig};
use nav_correction::sim::log::Record;
use nav_correction::sim::{Scenario, Simulator};
use std::fmt::Write;

const HEADER: &str =
    "t_s,mode,lat_rad,lon_rad,alt_m,vel_e_mps,vel_n_mps,vel_u_mps,sd_vel_e_mps,sd_vel_n_mps,sd_pos_e_m,sd_pos_n_m,sd_yaw_rad\n";

/// A corrected output on a whole second as a CSV row (1 Hz: 20 Hz stamps are exact multiples of
/// 0.05, nanosecond stamps within 1e-9 s of it).
fn row(o: &Output, out: &mut String) {
    if let Output::Corrected(c) = o {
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
}

fn csv(scenario: &str, duration_s: f64, cfg: PipelineConfig) -> String {
    let sc = Scenario::builtin_or_file(scenario).unwrap();
    let mut sim = Simulator::new(&sc, sc.seed, duration_s, 20.0).unwrap();
    let mut p = Pipeline::new(cfg).unwrap();
    let mut out = String::from(HEADER);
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

/// The committed bag `tests/golden/NAME/` (frozen input data) through the pipeline, every
/// input it holds in receive-time order, as `navc replay --bag` feeds it.
#[cfg(feature = "bag")]
fn bag_csv(name: &str, cfg: PipelineConfig) -> String {
    use nav_correction::bag::read::{BagReader, Topics};
    let dir = format!("{}/tests/golden/{name}", env!("CARGO_MANIFEST_DIR"));
    let mut p = Pipeline::new(cfg).unwrap();
    let mut out = String::from(HEADER);
    for item in BagReader::open(std::path::Path::new(&dir), Topics::default()).unwrap() {
        if let Some(i) = item.unwrap().msg.input() {
            for o in p.push(i).outputs {
                row(&o, &mut out);
            }
        }
    }
    for o in p.flush().outputs {
        row(&o, &mut out);
    }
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

/// Change indication from a bag (issue 22): the committed golden bag's 1 Hz output.
#[cfg(feature = "bag")]
#[test]
fn the_golden_bag_replays_to_the_committed_csv() {
    check("bag_dateline_outage_300s", bag_csv("dateline_outage_300s", PipelineConfig::default()));
}
