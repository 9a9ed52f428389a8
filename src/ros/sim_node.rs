//! `platform_sim`: plays a scenario of the simulator library onto the sensor topics at a rate
//! factor, with `/sim/truth` and `/clock`. Sim time starts at 0 and every header stamp is sim
//! time, so a node with `use_sim_time: true` sees one consistent clock.
//!
//! GNSS velocity goes out when it becomes available (`stamp + latency`), stamped with its
//! measurement time, as a real receiver's would: the node's lateness window must cover it.

use super::args::RosArgs;
use super::context::{self, make_context, new_node};
use super::convert::*;
use super::msg::*;
use super::qos::{self, QosWatch, Role};
use super::settings::SimSettings;
use super::RosError;
use crate::sim::log::Record;
use crate::sim::sensors::LatentGnssVelocity;
use crate::sim::{Scenario, Simulator};
use futures::{FutureExt, StreamExt};
use ros2_client::dds::rustdds::dds::statusevents::{DomainParticipantStatusEvent, StatusEvented};
use ros2_client::dds::Publisher;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

const ERROR_NAMES: [&str; 12] =
    ["dvx", "dvy", "alpha", "beta", "psi", "dlat", "dlon", "drift_x", "drift_y", "drift_z", "accel_err_x", "accel_err_y"];

struct Pubs {
    ins: Publisher<InsSolution>,
    prec: Publisher<PrecessionAngles>,
    diss: Publisher<DopplerVelocity>,
    gnss: Publisher<TwistWithCovarianceStamped>,
    fix: Publisher<NavSatFix>,
    truth: Publisher<SimTruth>,
    clock: Publisher<Clock>,
}

#[derive(Default, Debug)]
struct Sent {
    ins: u64,
    prec: u64,
    diss: u64,
    gnss: u64,
    fix: u64,
    truth: u64,
    failed: u64,
}

fn send<M: serde::Serialize>(p: &Publisher<M>, m: M, n: &mut u64, failed: &mut u64) {
    match p.publish(m) {
        Ok(()) => *n += 1,
        Err(_) => *failed += 1,
    }
}

/// The writers of `wanted` (topic names as published): a name that is none of the simulator's
/// topics is an error naming the parameter, not a wait that can only time out.
fn awaited_writers<G: Copy>(wanted: &[String], writers: &[(String, G)]) -> Result<Vec<(String, G)>, RosError> {
    let mut out: Vec<(String, G)> = Vec::new();
    for w in wanted {
        match writers.iter().find(|(n, _)| n == w) {
            Some((n, g)) if !out.iter().any(|(m, _)| m == n) => out.push((n.clone(), *g)),
            Some(_) => {}
            None => {
                let names: Vec<&str> = writers.iter().map(|(n, _)| n.as_str()).collect();
                return Err(RosError::Args(super::args::ArgsError::Param {
                    name: "wait_for_topics".into(),
                    why: format!("`{w}` is not one of this simulator's topics ({})", names.join(", ")),
                }));
            }
        }
    }
    Ok(out)
}

pub async fn run(args: RosArgs, name: String, namespace: String, s: SimSettings) -> Result<(), RosError> {
    let sc = Scenario::builtin_or_file(&s.scenario).map_err(|e| RosError::Scenario(e.to_string()))?;
    let seed = s.seed.unwrap_or(sc.seed);
    let duration = s.duration_s.unwrap_or_else(|| sc.duration());
    let rate = s.truth_rate_hz.unwrap_or(sc.truth_rate_hz);
    let mut sim = Simulator::new(&sc, seed, duration, rate).map_err(|e| RosError::Sim(e.to_string()))?;

    let fqn = super::args::fqn(&namespace, &name);
    let name_of = |default: &str| context::topic_name(&args, &name, &fqn, default);
    let [ins_n, prec_n, diss_n, gnss_n, fix_n, truth_n, clock_n] =
        ["/ins/solution", "/gyro/precession_angles", "/doppler/velocity", "/gnss/velocity", "/gnss/fix", "/sim/truth", "/clock"]
            .map(name_of);
    let endpoints: Vec<(String, Role)> =
        [&ins_n, &prec_n, &diss_n, &gnss_n, &fix_n, &truth_n, &clock_n].iter().map(|n| (n.to_string(), Role::Publisher)).collect();
    qos::validate(&s.qos_overrides, &endpoints)?;
    let (ctx, domain, range) = make_context()?;
    // listen before any endpoint exists so no match event is missed
    let status = ctx.domain_participant().status_listener();
    let mut status_s = Box::pin(status.as_async_status_stream());
    let mut node = new_node(&ctx, &args, &namespace, &name)?;
    let mut watch = QosWatch::default();
    let dds = |e: ros2_client::CreateError| RosError::Dds(format!("publisher: {e}"));
    macro_rules! publisher {
        ($n:expr, $pkg:expr, $ty:expr) => {{
            let o = s.qos_overrides.get(&$n).and_then(|t| t.publisher.as_ref());
            let q = qos::apply(&qos::reliable(s.qos_depth), o, s.qos_depth);
            let t = context::topic(&node, &$n, ($pkg, $ty), &q)?;
            let p = node.create_publisher(&t, Some(q.clone())).map_err(dds)?;
            watch.endpoint(p.guid(), &$n, Role::Publisher, &q);
            p
        }};
    }
    let pubs = Pubs {
        ins: publisher!(ins_n, "nav_correction_msgs", "InsSolution"),
        prec: publisher!(prec_n, "nav_correction_msgs", "PrecessionAngles"),
        diss: publisher!(diss_n, "nav_correction_msgs", "DopplerVelocity"),
        gnss: publisher!(gnss_n, "geometry_msgs", "TwistWithCovarianceStamped"),
        fix: publisher!(fix_n, "sensor_msgs", "NavSatFix"),
        truth: publisher!(truth_n, "nav_correction_msgs", "SimTruth"),
        clock: publisher!(clock_n, "rosgraph_msgs", "Clock"),
    };
    // a subscriber whose QoS cannot match is named, with the parameter that fixes it
    let mut watch_qos = move |ev: &DomainParticipantStatusEvent| {
        if let Some(m) = watch.on_event(ev) {
            log::warn!(target: "platform_sim", "{}", m.explain());
        }
    };
    let writers = [
        (ins_n, pubs.ins.guid()),
        (prec_n, pubs.prec.guid()),
        (diss_n, pubs.diss.guid()),
        (gnss_n, pubs.gnss.guid()),
        (fix_n, pubs.fix.guid()),
        (truth_n, pubs.truth.guid()),
        (clock_n, pubs.clock.guid()),
    ];
    let mut waiting = awaited_writers(&s.wait_for_topics, &writers)?;
    log::info!(
        target: "platform_sim",
        "{fqn}: scenario `{}` (seed {seed}), {duration:.1} s at {rate} Hz, rate factor {}, domain {domain}, discovery {range:?}",
        s.scenario,
        s.rate_factor
    );
    let mut sigterm = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).map_err(|e| RosError::Io(e.to_string()))?;
    let mut sigint = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt()).map_err(|e| RosError::Io(e.to_string()))?;

    if s.wait_for_subscriber_s > 0.0 && !waiting.is_empty() {
        let deadline = tokio::time::sleep(Duration::from_secs_f64(s.wait_for_subscriber_s)).fuse();
        futures::pin_mut!(deadline);
        loop {
            futures::select_biased! {
                _ = sigint.recv().fuse() => return Ok(()),
                _ = sigterm.recv().fuse() => return Ok(()),
                _ = deadline => {
                    let names: Vec<&str> = waiting.iter().map(|(n, _)| n.as_str()).collect();
                    log::warn!(target: "platform_sim", "no subscriber of {} after {} s; playing anyway", names.join(", "), s.wait_for_subscriber_s);
                    break;
                }
                ev = status_s.next().fuse() => match ev {
                    Some(ev @ DomainParticipantStatusEvent::RemoteReaderMatched { local_writer, .. }) => {
                        watch_qos(&ev);
                        waiting.retain(|(_, g)| *g != local_writer);
                        if waiting.is_empty() {
                            log::info!(target: "platform_sim", "{} each have a subscriber; playing", s.wait_for_topics.join(", "));
                            // let the other topics' matches land too
                            tokio::time::sleep(Duration::from_millis(200)).await;
                            break;
                        }
                    }
                    Some(ev) => watch_qos(&ev),
                    None => break,
                },
            }
        }
    }

    let mut sent = Sent::default();
    let mut gnss_queue: VecDeque<LatentGnssVelocity> = VecDeque::new();
    let mut records: Vec<Record> = Vec::new();
    let start = Instant::now();
    let (frame, body) = (s.frame_id.as_str(), s.child_frame_id.as_str());
    let mut interrupted = false;
    loop {
        records.clear();
        let more = sim.step(&mut |r| {
            records.push(r);
            Ok(())
        });
        match more {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(RosError::Sim(e.to_string())),
        }
        let tick = sim.tick_index();
        let t = tick as f64 / rate;
        let target = start + Duration::from_secs_f64(t / s.rate_factor);
        let stop = if target > Instant::now() + Duration::from_micros(500) {
            futures::select_biased! {
                _ = sigint.recv().fuse() => true,
                _ = sigterm.recv().fuse() => true,
                _ = tokio::time::sleep_until(target.into()).fuse() => false,
            }
        } else {
            // behind schedule: let the runtime see signals now and then
            if tick % 64 == 0 {
                tokio::task::yield_now().await;
            }
            sigint.recv().now_or_never().is_some() || sigterm.recv().now_or_never().is_some()
        };
        if stop {
            interrupted = true;
            break;
        }
        while let Some(Some(ev)) = status_s.next().now_or_never() {
            watch_qos(&ev);
        }
        let stamp = Time::from_secs_f64(t).unwrap_or_default();
        send(&pubs.clock, Clock { clock: stamp }, &mut 0, &mut sent.failed);
        for r in records.drain(..) {
            match r {
                Record::Truth { nav, errors } => {
                    if tick % s.truth_decimation as u64 != 0 {
                        continue;
                    }
                    let mut e = Vec::with_capacity(12);
                    e.extend_from_slice(&errors.x);
                    e.extend_from_slice(&errors.drift_rps);
                    e.extend_from_slice(&errors.accel_error_mps2);
                    let m = SimTruth {
                        header: header(nav.t_s, frame),
                        latitude: nav.lat_rad,
                        longitude: nav.lon_rad,
                        altitude: nav.alt_m,
                        velocity: Vector3 { x: nav.vel_enu_mps[0], y: nav.vel_enu_mps[1], z: nav.vel_enu_mps[2] },
                        roll: nav.roll_rad,
                        pitch: nav.pitch_rad,
                        yaw: nav.yaw_rad,
                        load_factor: nav.load_factor,
                        error_names: ERROR_NAMES.iter().map(|s| s.to_string()).collect(),
                        errors: e,
                    };
                    send(&pubs.truth, m, &mut sent.truth, &mut sent.failed);
                }
                Record::Ins(i) => send(&pubs.ins, ins_msg(&i, frame), &mut sent.ins, &mut sent.failed),
                Record::Precession(p) => {
                    let m = PrecessionAngles {
                        header: header(p.t_s, body),
                        delta: p.angles_rad[0],
                        lambda_angle: p.angles_rad[1],
                        theta: p.angles_rad[2],
                    };
                    send(&pubs.prec, m, &mut sent.prec, &mut sent.failed)
                }
                Record::Diss(d) => send(&pubs.diss, diss_msg(&d, body), &mut sent.diss, &mut sent.failed),
                Record::GnssVelocity(g) => gnss_queue.push_back(g),
                Record::GnssFix(f) => {
                    let m = NavSatFix {
                        header: header(f.stamp_s, frame),
                        status: NavSatStatus { status: 0, service: 1 },
                        latitude: f.lat_rad.to_degrees(),
                        longitude: f.lon_rad.to_degrees(),
                        altitude: f.alt_m,
                        position_covariance: f.position_covariance_m2,
                        position_covariance_type: f.position_covariance_type,
                    };
                    send(&pubs.fix, m, &mut sent.fix, &mut sent.failed)
                }
            }
        }
        while gnss_queue.front().is_some_and(|g| g.available_s <= t + 1e-9) {
            let g = gnss_queue.pop_front().expect("front");
            send(&pubs.gnss, gnss_msg(&g.sample, frame), &mut sent.gnss, &mut sent.failed);
        }
    }
    let wall = start.elapsed().as_secs_f64();
    if !interrupted {
        // keep /clock alive a moment at the final time (frozen, as a simulator that has stopped):
        // late readers drain, and nothing downstream sees time run on without data
        let t_end = Time::from_secs_f64(sim.tick_index() as f64 / rate).unwrap_or_default();
        let linger_end = Instant::now() + Duration::from_secs_f64(s.linger_s);
        while Instant::now() < linger_end {
            send(&pubs.clock, Clock { clock: t_end }, &mut 0, &mut sent.failed);
            futures::select_biased! {
                _ = sigint.recv().fuse() => break,
                _ = sigterm.recv().fuse() => break,
                _ = tokio::time::sleep(Duration::from_millis(50)).fuse() => {}
            }
        }
    }
    log::info!(
        target: "platform_sim",
        "{} at {:.1} s sim / {wall:.2} s wall ({:.1}× real time): sent ins {} precession {} diss {} gnss {} fix {} truth {}; {} publish failures",
        if interrupted { "interrupted" } else { "done" },
        sim.tick_index() as f64 / rate,
        sim.tick_index() as f64 / rate / wall.max(1e-9),
        sent.ins,
        sent.prec,
        sent.diss,
        sent.gnss,
        sent.fix,
        sent.truth,
        sent.failed
    );
    // the same bounded teardown as the node's
    super::main_support::arm_exit_watchdog(Duration::from_secs(1));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wait_for_topics_names_the_writers_and_refuses_an_unknown_topic() {
        let writers = [("/ins/solution".to_string(), 1u8), ("/sim/truth".to_string(), 2), ("/clock".to_string(), 3)];
        let w = |names: &[&str]| awaited_writers(&names.iter().map(|s| s.to_string()).collect::<Vec<_>>(), &writers);
        assert_eq!(w(&["/sim/truth", "/ins/solution", "/sim/truth"]).unwrap(), vec![("/sim/truth".into(), 2), ("/ins/solution".into(), 1)]);
        assert!(w(&[]).unwrap().is_empty());
        let e = w(&["/ins/solution", "/sim/truht"]).unwrap_err().to_string();
        assert!(e.contains("wait_for_topics") && e.contains("/sim/truht") && e.contains("/clock"), "{e}");
    }
}
