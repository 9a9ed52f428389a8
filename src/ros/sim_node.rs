//! `platform_sim`: plays a scenario of the simulator library onto the sensor topics at a rate
//! factor, with `/sim/truth` and `/clock`. Sim time starts at 0 and every header stamp is sim
//! time, so a node with `use_sim_time: true` sees one consistent clock.
//!
//! GNSS velocity goes out when it becomes available (`stamp + latency`), stamped with its
//! measurement time, as a real receiver's would: the node's lateness window must cover it.

use super::qos::{self, QosWatch};
use super::rcl::args::RosArgs;
use super::rcl::context::{self, make_context, new_node};
use super::RosError;
use crate::params::qos::Role;
use crate::params::settings::{SimSettings, SIM_TOPICS as TOPICS};
use crate::params::ParamError;
use crate::sim::log::Record;
use crate::sim::sensors::LatentGnssVelocity;
use crate::sim::{Scenario, Simulator};
use crate::wire::convert::*;
use crate::wire::msg::*;
use futures::{FutureExt, Stream, StreamExt};
use ros2_client::dds::rustdds::dds::statusevents::{DomainParticipantStatusEvent, StatusEvented};
use ros2_client::dds::rustdds::GUID;
use ros2_client::dds::{Node, Publisher};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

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
                return Err(ParamError::Param {
                    name: "wait_for_topics".into(),
                    why: format!("`{w}` is not one of this simulator's topics ({})", names.join(", ")),
                }
                .into());
            }
        }
    }
    Ok(out)
}

/// One publisher of ours, with its QoS (the default, reliable, with the topic's override), on the
/// QoS watch.
fn publisher<M: serde::Serialize>(
    node: &mut Node,
    s: &SimSettings,
    watch: &mut QosWatch,
    n: &str,
    ty: (&str, &str),
) -> Result<Publisher<M>, RosError> {
    let o = s.qos_overrides.get(n).and_then(|t| t.publisher.as_ref());
    let q = qos::apply(&qos::reliable(s.qos_depth), o, s.qos_depth);
    let t = context::topic(node, n, ty, &q)?;
    let p = node.create_publisher(&t, Some(q.clone())).map_err(|e| RosError::Dds(format!("publisher: {e}")))?;
    watch.endpoint(p.guid(), n, Role::Publisher, &q);
    Ok(p)
}

impl Pubs {
    /// The publishers on the topics `names` (in the order of [`TOPICS`]).
    fn open(node: &mut Node, s: &SimSettings, watch: &mut QosWatch, names: &[String; 7]) -> Result<Self, RosError> {
        let [ins_n, prec_n, diss_n, gnss_n, fix_n, truth_n, clock_n] = names;
        Ok(Pubs {
            ins: publisher(node, s, watch, ins_n, ("nav_correction_msgs", "InsSolution"))?,
            prec: publisher(node, s, watch, prec_n, ("nav_correction_msgs", "PrecessionAngles"))?,
            diss: publisher(node, s, watch, diss_n, ("nav_correction_msgs", "DopplerVelocity"))?,
            gnss: publisher(node, s, watch, gnss_n, ("geometry_msgs", "TwistWithCovarianceStamped"))?,
            fix: publisher(node, s, watch, fix_n, ("sensor_msgs", "NavSatFix"))?,
            truth: publisher(node, s, watch, truth_n, ("nav_correction_msgs", "SimTruth"))?,
            clock: publisher(node, s, watch, clock_n, ("rosgraph_msgs", "Clock"))?,
        })
    }

    /// Each topic's writer.
    fn writers(&self, names: &[String; 7]) -> Vec<(String, GUID)> {
        let guids =
            [self.ins.guid(), self.prec.guid(), self.diss.guid(), self.gnss.guid(), self.fix.guid(), self.truth.guid(), self.clock.guid()];
        names.iter().cloned().zip(guids).collect()
    }
}

/// A subscriber whose QoS cannot match is named, with the parameter that fixes it.
fn watch_qos(watch: &mut QosWatch, ev: &DomainParticipantStatusEvent) {
    if let Some(m) = watch.on_event(ev) {
        log::warn!(target: "platform_sim", "{}", m.explain());
    }
}

/// SIGINT and SIGTERM.
struct Signals {
    int: tokio::signal::unix::Signal,
    term: tokio::signal::unix::Signal,
}

impl Signals {
    fn new() -> Result<Self, RosError> {
        let signal = |k| tokio::signal::unix::signal(k).map_err(|e| RosError::Io(e.to_string()));
        Ok(Signals {
            term: signal(tokio::signal::unix::SignalKind::terminate())?,
            int: signal(tokio::signal::unix::SignalKind::interrupt())?,
        })
    }

    /// Either signal.
    async fn recv(&mut self) {
        futures::select_biased! {
            _ = self.int.recv().fuse() => {},
            _ = self.term.recv().fuse() => {},
        }
    }

    /// Whether either signal came, without waiting.
    fn arrived(&mut self) -> bool {
        self.int.recv().now_or_never().is_some() || self.term.recv().now_or_never().is_some()
    }
}

/// Until each writer of `waiting` has a subscriber (then a moment more for the other topics'
/// matches), or `wait_for_subscriber_s` passed. False when a signal came first.
async fn wait_for_subscribers(
    s: &SimSettings,
    waiting: &mut Vec<(String, GUID)>,
    status_s: &mut (impl Stream<Item = DomainParticipantStatusEvent> + Unpin),
    watch: &mut QosWatch,
    signals: &mut Signals,
) -> bool {
    let deadline = tokio::time::sleep(Duration::from_secs_f64(s.wait_for_subscriber_s)).fuse();
    futures::pin_mut!(deadline);
    loop {
        futures::select_biased! {
            _ = signals.recv().fuse() => return false,
            _ = deadline => {
                let names: Vec<&str> = waiting.iter().map(|(n, _)| n.as_str()).collect();
                log::warn!(target: "platform_sim", "no subscriber of {} after {} s; playing anyway", names.join(", "), s.wait_for_subscriber_s);
                return true;
            }
            ev = status_s.next().fuse() => match ev {
                Some(ev @ DomainParticipantStatusEvent::RemoteReaderMatched { local_writer, .. }) => {
                    watch_qos(watch, &ev);
                    waiting.retain(|(_, g)| *g != local_writer);
                    if waiting.is_empty() {
                        log::info!(target: "platform_sim", "{} each have a subscriber; playing", s.wait_for_topics.join(", "));
                        // let the other topics' matches land too
                        tokio::time::sleep(Duration::from_millis(200)).await;
                        return true;
                    }
                }
                Some(ev) => watch_qos(watch, &ev),
                None => return true,
            },
        }
    }
}

pub async fn run(args: RosArgs, name: String, namespace: String, s: SimSettings) -> Result<(), RosError> {
    let sc = Scenario::builtin_or_file(&s.scenario).map_err(|e| RosError::Scenario(e.to_string()))?;
    let seed = s.seed.unwrap_or(sc.seed);
    let duration = s.duration_s.unwrap_or_else(|| sc.duration());
    let rate = s.truth_rate_hz.unwrap_or(sc.truth_rate_hz);
    let mut sim = Simulator::new(&sc, seed, duration, rate).map_err(|e| RosError::Sim(e.to_string()))?;

    let fqn = crate::params::file::fqn(&namespace, &name);
    let names = TOPICS.map(|default| context::topic_name(&args, &name, &fqn, default));
    let endpoints = SimSettings::endpoints(|default| context::topic_name(&args, &name, &fqn, default));
    crate::params::qos::validate(&s.qos_overrides, &endpoints)?;
    let (ctx, domain, range) = make_context()?;
    // listen before any endpoint exists so no match event is missed
    let status = ctx.domain_participant().status_listener();
    let mut status_s = Box::pin(status.as_async_status_stream());
    let mut node = new_node(&ctx, &args, &namespace, &name)?;
    let mut watch = QosWatch::default();
    let pubs = Pubs::open(&mut node, &s, &mut watch, &names)?;
    let mut waiting = awaited_writers(&s.wait_for_topics, &pubs.writers(&names))?;
    log::info!(
        target: "platform_sim",
        "{fqn}: scenario `{}` (seed {seed}), {duration:.1} s at {rate} Hz, rate factor {}, domain {domain}, discovery {range:?}",
        s.scenario,
        s.rate_factor
    );
    let mut signals = Signals::new()?;
    if s.wait_for_subscriber_s > 0.0
        && !waiting.is_empty()
        && !wait_for_subscribers(&s, &mut waiting, &mut status_s, &mut watch, &mut signals).await
    {
        return Ok(());
    }
    let mut player = Player { s: &s, pubs: &pubs, rate, start: Instant::now(), sent: Sent::default(), gnss_queue: VecDeque::new() };
    let interrupted = player.play(&mut sim, &mut status_s, &mut watch, &mut signals).await?;
    let wall = player.start.elapsed().as_secs_f64();
    if !interrupted {
        player.linger(sim.tick_index() as f64 / rate, &mut signals).await;
    }
    player.say_done(interrupted, sim.tick_index() as f64 / rate, wall);
    // the same bounded teardown as the node's
    super::rcl::main_support::arm_exit_watchdog(Duration::from_secs(1));
    Ok(())
}

/// The scenario as it plays: every tick's records out at the tick's time.
struct Player<'a> {
    s: &'a SimSettings,
    pubs: &'a Pubs,
    /// Ticks per second of sim time.
    rate: f64,
    start: Instant,
    sent: Sent,
    /// GNSS velocity samples waiting for their `available_s`.
    gnss_queue: VecDeque<LatentGnssVelocity>,
}

impl Player<'_> {
    /// Every tick until the scenario ends; true when a signal stopped it.
    async fn play(
        &mut self,
        sim: &mut Simulator,
        status_s: &mut (impl Stream<Item = DomainParticipantStatusEvent> + Unpin),
        watch: &mut QosWatch,
        signals: &mut Signals,
    ) -> Result<bool, RosError> {
        let mut records: Vec<Record> = Vec::new();
        loop {
            records.clear();
            let more = sim.step(&mut |r| {
                records.push(r);
                Ok(())
            });
            match more {
                Ok(true) => {}
                Ok(false) => return Ok(false),
                Err(e) => return Err(RosError::Sim(e.to_string())),
            }
            let tick = sim.tick_index();
            let t = tick as f64 / self.rate;
            if self.pace(tick, t, signals).await {
                return Ok(true);
            }
            while let Some(Some(ev)) = status_s.next().now_or_never() {
                watch_qos(watch, &ev);
            }
            self.publish_tick(tick, t, &mut records);
        }
    }

    /// Wait for sim time `t` (tick `tick`) at the rate factor; true when a signal came.
    async fn pace(&self, tick: u64, t: f64, signals: &mut Signals) -> bool {
        let target = self.start + Duration::from_secs_f64(t / self.s.rate_factor);
        if target > Instant::now() + Duration::from_micros(500) {
            futures::select_biased! {
                _ = signals.recv().fuse() => true,
                _ = tokio::time::sleep_until(target.into()).fuse() => false,
            }
        } else {
            // behind schedule: let the runtime see signals now and then
            if tick % 64 == 0 {
                tokio::task::yield_now().await;
            }
            signals.arrived()
        }
    }

    /// `/clock`, then the tick's records, then the GNSS samples available by now.
    fn publish_tick(&mut self, tick: u64, t: f64, records: &mut Vec<Record>) {
        let stamp = Time::from_secs_f64(t).unwrap_or_default();
        send(&self.pubs.clock, Clock { clock: stamp }, &mut 0, &mut self.sent.failed);
        for r in records.drain(..) {
            self.publish_record(tick, r);
        }
        while self.gnss_queue.front().is_some_and(|g| g.available_s <= t + 1e-9) {
            let g = self.gnss_queue.pop_front().expect("front");
            send(&self.pubs.gnss, gnss_msg(&g.sample, &self.s.frame_id), &mut self.sent.gnss, &mut self.sent.failed);
        }
    }

    fn publish_record(&mut self, tick: u64, r: Record) {
        let (p, sent) = (self.pubs, &mut self.sent);
        let (frame, body) = (self.s.frame_id.as_str(), self.s.child_frame_id.as_str());
        match r {
            Record::Truth { nav, errors } => {
                if tick % self.s.truth_decimation as u64 == 0 {
                    send(&p.truth, truth_msg(&nav, &errors, frame), &mut sent.truth, &mut sent.failed);
                }
            }
            Record::Ins(i) => send(&p.ins, ins_msg(&i, frame), &mut sent.ins, &mut sent.failed),
            Record::Precession(a) => send(&p.prec, precession_msg(&a, body), &mut sent.prec, &mut sent.failed),
            Record::Diss(d) => send(&p.diss, diss_msg(&d, body), &mut sent.diss, &mut sent.failed),
            Record::GnssVelocity(g) => self.gnss_queue.push_back(g),
            Record::GnssFix(f) => send(&p.fix, fix_msg(&f, frame), &mut sent.fix, &mut sent.failed),
        }
    }

    /// Keep /clock alive a moment at the final time `t_end_s` (frozen, as a simulator that has
    /// stopped): late readers drain, and nothing downstream sees time run on without data.
    async fn linger(&mut self, t_end_s: f64, signals: &mut Signals) {
        let t_end = Time::from_secs_f64(t_end_s).unwrap_or_default();
        let linger_end = Instant::now() + Duration::from_secs_f64(self.s.linger_s);
        while Instant::now() < linger_end {
            send(&self.pubs.clock, Clock { clock: t_end }, &mut 0, &mut self.sent.failed);
            futures::select_biased! {
                _ = signals.recv().fuse() => break,
                _ = tokio::time::sleep(Duration::from_millis(50)).fuse() => {}
            }
        }
    }

    fn say_done(&self, interrupted: bool, sim_s: f64, wall: f64) {
        let sent = &self.sent;
        log::info!(
            target: "platform_sim",
            "{} at {sim_s:.1} s sim / {wall:.2} s wall ({:.1}× real time): sent ins {} precession {} diss {} gnss {} fix {} truth {}; {} publish failures",
            if interrupted { "interrupted" } else { "done" },
            sim_s / wall.max(1e-9),
            sent.ins,
            sent.prec,
            sent.diss,
            sent.gnss,
            sent.fix,
            sent.truth,
            sent.failed
        );
    }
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
