//! What arrives on the sensor topics: per-topic statistics, the policy that follows one publisher
//! per topic, the order a turn's backlog is fed in, and the booking of what the pipeline did with
//! each message. Kept apart from the loop so each rule reads (and is tested) on its own.

use super::endpoints::{SensorStream, SensorStreams};
use super::health::InputSnapshot;
use super::NavNode;
use crate::fusion::{Input, InputKind, Outcome, Verdict};
use futures::{FutureExt, Stream, StreamExt};
use ros2_client::dds::rustdds::DomainParticipantStatusEvent;
use ros2_client::log::LogLevel;
use ros2_client::{Gid, MessageInfo};
use std::collections::{HashMap, VecDeque};
use std::time::{Duration, Instant};

/// Inputs in the order of `InputStats` in [`NavNode::inputs`].
pub(super) const INS: usize = 0;
pub(super) const GNSS: usize = 1;
pub(super) const DISS: usize = 2;
pub(super) const PRECESSION: usize = 3;
pub(super) const FIX: usize = 4;
pub(super) const SENSORS: usize = 5;

/// INS latencies kept for the percentiles in /diagnostics (a rolling window, so the figures are
/// there at any rate, not only when a message fell in the last period).
const LATENCY_WINDOW: usize = 4096;

/// Per-input-topic bookkeeping for /diagnostics.
#[derive(Clone, Debug, Default)]
pub(super) struct InputStats {
    pub(super) topic: String,
    received: u64,
    pub(super) malformed: u64,
    rejected: u64,
    late: u64,
    /// Node clock at the last message, s.
    last_rx_s: Option<f64>,
    /// Messages since the last diagnostics report (for a rate).
    since_report: u64,
    /// Samples a publisher sent that never reached us (gaps in its sequence numbers: a writer
    /// history or reader queue overflowed; a publisher restarting mid-stream is not counted).
    lost: u64,
    last_seq: HashMap<Gid, i64>,
    /// Every publisher seen on the topic, with the wall time of its last sample.
    publishers: HashMap<Gid, Instant>,
    /// The publisher the node follows (policy: the first; another only after it fell silent).
    followed: Option<Gid>,
    /// Samples from publishers not followed, dropped.
    ignored: u64,
    /// Publisher switches after the followed one fell silent.
    switches: u64,
}

impl InputStats {
    pub(super) fn new(topic: &str) -> Self {
        InputStats { topic: topic.to_string(), ..Default::default() }
    }

    /// A decodable message arrived at node time `now_s`: counted, and judged by the publisher
    /// policy ([`InputStats::admit`]). Returns whether it is fused, and a line to log.
    pub(super) fn arrived(&mut self, info: &MessageInfo, now_s: f64, silence: Duration) -> (bool, Option<String>) {
        self.sequence(info);
        self.received += 1;
        self.since_report += 1;
        self.last_rx_s = Some(now_s);
        self.admit(info, silence)
    }

    /// A message that did not decode: counted; a line to log at every power of two.
    pub(super) fn malformed(&mut self, e: &dyn std::fmt::Display) -> Option<String> {
        self.received += 1;
        self.malformed += 1;
        self.malformed.is_power_of_two().then(|| format!("{}: could not decode a message ({} so far): {e}", self.topic, self.malformed))
    }

    fn sequence(&mut self, info: &MessageInfo) {
        let seq = info.sequence_number();
        if let Some(prev) = self.last_seq.insert(info.publisher_gid(), seq) {
            if seq > prev + 1 {
                self.lost += (seq - prev - 1) as u64;
            }
        }
    }

    /// Two sources on one input topic corrupt the estimate (two INS clocks, two receivers'
    /// samples with one stamp). Policy: follow one publisher — the first seen — and drop the
    /// others' samples (counted, reported); follow another only when the followed one has been
    /// silent for `silence`. Returns whether this sample is from the followed publisher.
    fn admit(&mut self, info: &MessageInfo, silence: Duration) -> (bool, Option<String>) {
        let gid = info.publisher_gid();
        let now = Instant::now();
        self.publishers.insert(gid, now);
        match self.followed {
            Some(f) if f == gid => (true, None),
            Some(f) => {
                let silent = self.publishers.get(&f).is_none_or(|t| now.duration_since(*t) > silence);
                if silent {
                    self.follow_another(gid)
                } else {
                    self.ignore(silence)
                }
            }
            None => {
                self.followed = Some(gid);
                (true, None)
            }
        }
    }

    fn follow_another(&mut self, gid: Gid) -> (bool, Option<String>) {
        self.followed = Some(gid);
        self.switches += 1;
        let note = format!(
            "{}: the followed publisher fell silent; now following another ({} publishers seen)",
            self.topic,
            self.publishers.len()
        );
        (true, Some(note))
    }

    fn ignore(&mut self, silence: Duration) -> (bool, Option<String>) {
        self.ignored += 1;
        let note = self.ignored.is_power_of_two().then(|| {
            format!(
                "{}: {} publishers on one input topic; following the first, ignoring the others ({} samples so far)",
                self.topic,
                self.active(silence),
                self.ignored
            )
        });
        (false, note)
    }

    /// Publishers heard from within `window`.
    fn active(&self, window: Duration) -> usize {
        let now = Instant::now();
        self.publishers.values().filter(|t| now.duration_since(**t) <= window).count()
    }

    /// `n` more messages refused; a line to log when the count passes a power of two.
    fn reject(&mut self, n: u64) -> Option<String> {
        let was = self.rejected;
        self.rejected += n;
        (n > 0 && (was + 1..=self.rejected).any(u64::is_power_of_two))
            .then(|| format!("{}: rejected a message with non-finite or invalid values ({} so far)", self.topic, self.rejected))
    }

    /// `n` more messages older than the fusion horizon; a line to log at a power of two.
    fn drop_late(&mut self, n: u64, max_latency_s: f64) -> Option<String> {
        self.late += n;
        (n > 0 && self.late.is_power_of_two()).then(|| {
            format!(
                "{}: dropped a message older than the fusion horizon (filter.max_latency_s = {max_latency_s} s; {} so far)",
                self.topic, self.late
            )
        })
    }

    /// The topic's figures for a diagnostics report at node time `now_s`, `dt_s` after the last
    /// one (which restarts the rate count); publishers count when heard from within `window`.
    pub(super) fn report(&mut self, ins: bool, now_s: f64, window: Duration, dt_s: f64) -> InputSnapshot {
        let snapshot = InputSnapshot {
            topic: self.topic.clone(),
            ins,
            age_s: self.last_rx_s.map(|t| now_s - t),
            publishers: self.active(window),
            received: self.received,
            malformed: self.malformed,
            rejected: self.rejected,
            late: self.late,
            lost: self.lost,
            ignored: self.ignored,
            switches: self.switches,
            rate_hz: self.since_report as f64 / dt_s,
        };
        self.since_report = 0;
        snapshot
    }
}

/// A sensor message as taken from its reader: the pipeline input, or why it could not be decoded.
pub(super) type Taken = Result<(Input, MessageInfo), String>;

/// Sensor messages taken from the readers in one loop turn, fed in the order they were written.
/// When the node falls behind, every reader holds a backlog, and an unbiased select takes them in
/// random order across topics: an INS sample could go in dozens of samples ahead of the
/// precession angles written before it. Each topic keeps its own order (a source's stamps going
/// backwards are its fault, diagnosed as such); across topics the oldest source timestamp goes
/// first (the receive time without one, then arrival).
#[derive(Default)]
pub(super) struct Inbox {
    queues: [VecDeque<(i64, u64, Taken)>; SENSORS],
    arrivals: u64,
}

impl Inbox {
    pub(super) fn push(&mut self, which: usize, m: Taken) {
        let written = match &m {
            Ok((_, info)) => written_ns(info),
            Err(_) => None,
        };
        // undecodable: no stamp to order by; taken before the decodable ones of the turn
        let key = written.unwrap_or(i64::MIN);
        self.arrivals += 1;
        self.queues[which].push_back((key, self.arrivals, m));
    }

    pub(super) fn pop(&mut self) -> Option<(usize, Taken)> {
        let which = (0..SENSORS).filter(|&k| !self.queues[k].is_empty()).min_by_key(|&k| {
            let (key, arrival, _) = &self.queues[k][0];
            (*key, *arrival)
        })?;
        self.queues[which].pop_front().map(|(_, _, m)| (which, m))
    }

    pub(super) fn is_empty(&self) -> bool {
        self.queues.iter().all(|q| q.is_empty())
    }
}

/// When a message was written: its source timestamp, else its receive time, ns.
// Not inlined on purpose: inlined into the match on a `Taken`, rustc 1.95's LLVM turns the choice
// between the two stamps into one load indexed by a tag it reads before the Ok/Err check, so an
// undecodable message (whose bytes there are not a tag) made the node segfault
// (rust-lang/rust#159035, llvm/llvm-project#208611). Here `info` is always a valid MessageInfo.
#[inline(never)]
fn written_ns(info: &MessageInfo) -> Option<i64> {
    info.source_timestamp().or(info.received_timestamp()).map(|t| t.to_nanos())
}

/// The topic of an input kind.
pub(super) fn topic_of(kind: InputKind) -> usize {
    match kind {
        InputKind::Ins => INS,
        InputKind::GnssVelocity => GNSS,
        InputKind::Diss => DISS,
        InputKind::Precession => PRECESSION,
        InputKind::GnssFix => FIX,
    }
}

/// Book the pipeline's verdicts of one push on their topics (a precession sample held ahead of
/// the INS is judged when an INS sample releases it: on its own topic); the warning to log, if
/// any (one line per push: the last that applies). `refused_steps`: the estimator's refused
/// steps so far.
pub(super) fn book(inputs: &mut [InputStats], verdicts: &[Verdict], refused_steps: u64, max_latency_s: f64) -> Option<String> {
    let mut warn = None;
    for v in verdicts {
        let st = &mut inputs[topic_of(v.input)];
        warn = match v.outcome {
            Outcome::Invalid(_) | Outcome::TimeOutlier => st.reject(1),
            Outcome::Late => st.drop_late(1, max_latency_s),
            Outcome::Refused(_) if refused_steps.is_power_of_two() => {
                Some(format!("the estimator refused a step ({refused_steps} so far; state kept)"))
            }
            _ => None,
        }
        .or(warn);
    }
    warn
}

/// INS received → corrected published, µs: the last `LATENCY_WINDOW` samples.
pub(super) struct Latency {
    us: VecDeque<f64>,
}

impl Default for Latency {
    fn default() -> Self {
        Latency { us: VecDeque::with_capacity(LATENCY_WINDOW) }
    }
}

impl Latency {
    /// The node's own share of the latency: datagram received by RustDDS (or, without that
    /// stamp, the message taken from the reader at `taken`) → outputs published.
    fn record(&mut self, info: &MessageInfo, taken: Instant) {
        let now_ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0);
        let us = match info.received_timestamp() {
            Some(rx) if now_ns >= rx.to_nanos() => (now_ns - rx.to_nanos()) as f64 * 1e-3,
            _ => taken.elapsed().as_secs_f64() * 1e6,
        };
        if self.us.len() == LATENCY_WINDOW {
            self.us.pop_front();
        }
        self.us.push_back(us);
    }

    /// p50, p99 and max of the window, µs; none before the first sample.
    pub(super) fn percentiles(&self) -> Option<[f64; 3]> {
        if self.us.is_empty() {
            return None;
        }
        let mut lat: Vec<f64> = self.us.iter().copied().collect();
        lat.sort_by(|a, b| a.total_cmp(b));
        Some([0.5, 0.99, 1.0].map(|q| lat[((lat.len() - 1) as f64 * q).round() as usize]))
    }
}

impl NavNode {
    /// One input through the pipeline, booked on its topic.
    pub(super) fn feed(&mut self, which: usize, input: Input, info: &MessageInfo) {
        if self.dropped_unless_active(which) {
            return;
        }
        let taken = Instant::now();
        let now = self.now_s();
        let silence = Duration::from_secs_f64(self.settings.publisher_timeout_s);
        let (admitted, note) = self.inputs[which].arrived(info, now, silence);
        if let Some(n) = note {
            self.say(LogLevel::Warn, &n);
        }
        if !admitted {
            return;
        }
        let Some(pipeline) = self.pipeline.as_mut() else { return };
        let step = pipeline.push(input);
        let refused_steps = pipeline.counters().refused_steps;
        if let Some(w) = book(&mut self.inputs, &step.verdicts, refused_steps, self.settings.filter.max_latency_s) {
            self.say(LogLevel::Warn, &w);
        }
        self.emit(step.outputs);
        if which == INS {
            self.latency.record(info, taken);
        }
    }

    /// A message of input `which` that did not decode.
    pub(super) fn malformed(&mut self, which: usize, e: &dyn std::fmt::Display) {
        if let Some(msg) = self.inputs[which].malformed(e) {
            self.say(LogLevel::Warn, &msg);
        }
    }

    /// Whether a companion reader's sample is fused: it comes from a publisher the reliable reader
    /// cannot match (a reliable publisher's samples reach both readers; the reliable one's count).
    /// An undecodable one has no publisher to tell: counted only while the companion serves one.
    pub(super) fn companion_admits(&self, which: usize, m: &Taken) -> bool {
        match m {
            Ok((_, info)) => self.qos_watch.served_by_companion(info.publisher_gid().into()),
            Err(_) => self.qos_watch.served().contains_key(self.inputs[which].topic.as_str()),
        }
    }
}

impl NavNode {
    /// The backlog, if the node fell behind: whatever the readers hold now, then fed in write order.
    pub(super) fn finish_turn(
        &mut self,
        turn: &mut Turn,
        sensors: &mut SensorStreams,
        status: &mut (impl Stream<Item = DomainParticipantStatusEvent> + Unpin),
    ) {
        turn.drain(sensors);
        if !turn.from_companion.is_empty() {
            // a sensor-data publisher's first samples may come before its discovery event is taken
            while let Some(Some(ev)) = status.next().now_or_never() {
                self.on_status(&ev);
            }
            for (which, m) in turn.from_companion.drain(..) {
                if self.companion_admits(which, &m) {
                    turn.inbox.push(which, m);
                }
            }
        }
        while let Some((which, m)) = turn.inbox.pop() {
            match m {
                Ok((input, info)) => self.feed(which, input, &info),
                Err(e) => self.malformed(which, &e),
            }
        }
    }
}

/// Messages taken from one reader per loop turn at most (the rest wait for the next turn).
const DRAIN_MAX: usize = 256;

/// The sensor messages of one loop turn.
#[derive(Default)]
pub(super) struct Turn {
    inbox: Inbox,
    /// Companion samples of this turn, admitted once the status events so far are taken.
    from_companion: Vec<(usize, Taken)>,
}

impl Turn {
    pub(super) fn take(&mut self, which: usize, (companion, m): (bool, Taken)) {
        if companion {
            self.from_companion.push((which, m));
        } else {
            self.inbox.push(which, m);
        }
    }

    pub(super) fn is_empty(&self) -> bool {
        self.inbox.is_empty() && self.from_companion.is_empty()
    }

    /// Whatever the readers hold now, up to `DRAIN_MAX` each, in the inputs' order.
    fn drain(&mut self, s: &mut SensorStreams) {
        self.drain_one(INS, &mut s.ins);
        self.drain_one(GNSS, &mut s.gnss);
        self.drain_one(DISS, &mut s.diss);
        self.drain_one(PRECESSION, &mut s.prec);
        if let Some(f) = s.fix.as_mut() {
            self.drain_one(FIX, f);
        }
    }

    fn drain_one(&mut self, which: usize, s: &mut SensorStream) {
        for _ in 0..DRAIN_MAX {
            match s.next().now_or_never() {
                Some(Some(m)) => self.take(which, m),
                _ => break,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aid::{Rejection, SampleError};
    use crate::estimate::EstimateError;
    use crate::measure::PrecessionSample;
    use ros2_client::ROSTime;

    fn msg(id: f64, source_ns: Option<i64>, received_ns: Option<i64>) -> Taken {
        let info = MessageInfo::new(received_ns.map(ROSTime::from_nanos), source_ns.map(ROSTime::from_nanos), 1, Gid::default(), None);
        Ok((Input::Precession(PrecessionSample { t_s: id, angles_rad: [0.0; 3] }), info))
    }

    fn id(m: &Taken) -> f64 {
        match m {
            Ok((Input::Precession(p), _)) => p.t_s,
            Ok(_) => unreachable!(),
            Err(_) => f64::NAN,
        }
    }

    /// A backlog is fed in the order it was written across topics, each topic in its own order (a
    /// stamp going backwards within a topic stays where its source put it).
    // See issue 12.
    #[test]
    fn inbox_feeds_a_backlog_in_write_order_keeping_each_topic_order() {
        let mut b = Inbox::default();
        // taken topic by topic, as the drain does
        b.push(INS, msg(1.0, Some(10), Some(100)));
        b.push(INS, msg(2.0, Some(30), Some(101)));
        b.push(INS, msg(3.0, Some(20), Some(102))); // written before 2.0's time: its own source's fault
        b.push(PRECESSION, msg(4.0, Some(15), Some(90)));
        b.push(PRECESSION, msg(5.0, Some(25), Some(91)));
        b.push(GNSS, msg(6.0, None, Some(22))); // no source timestamp: its receive time
        b.push(DISS, Err("bad CDR".into()));
        b.push(FIX, msg(7.0, Some(25), None)); // a tie with 5.0: arrival breaks it
        let mut order = Vec::new();
        while let Some((which, m)) = b.pop() {
            order.push((which, id(&m)));
        }
        let want = [(DISS, f64::NAN), (INS, 1.0), (PRECESSION, 4.0), (GNSS, 6.0), (PRECESSION, 5.0), (FIX, 7.0), (INS, 2.0), (INS, 3.0)];
        assert_eq!(order.len(), want.len());
        for (got, want) in order.iter().zip(want) {
            assert_eq!(got.0, want.0, "{order:?}");
            assert!(got.1 == want.1 || (got.1.is_nan() && want.1.is_nan()), "{order:?}");
        }
        assert!(b.pop().is_none());
        assert!(b.is_empty());
    }

    fn verdict(input: InputKind, outcome: Outcome) -> Verdict {
        Verdict { input, t_s: 1.0, outcome }
    }

    fn inputs() -> Vec<InputStats> {
        ["/ins", "/gnss", "/diss", "/precession", "/fix"].map(InputStats::new).to_vec()
    }

    #[test]
    fn precession_angles_released_by_another_input_are_booked_on_their_own_topic() {
        // an INS push releasing two held precession angles, both refused, and one of its own
        let invalid = || Outcome::Invalid(SampleError::StampNotFinite);
        let v = [
            verdict(InputKind::Ins, Outcome::TimeOutlier),
            verdict(InputKind::Precession, invalid()),
            verdict(InputKind::Precession, Outcome::TimeOutlier),
            verdict(InputKind::Ins, Outcome::Accepted),
        ];
        let mut st = inputs();
        let warn = book(&mut st, &v, 0, 0.5);
        assert_eq!((st[INS].rejected, st[PRECESSION].rejected), (1, 2));
        // the last line that applies: the precession topic's
        assert_eq!(warn.as_deref(), Some("/precession: rejected a message with non-finite or invalid values (2 so far)"));
    }

    #[test]
    fn late_and_refused_steps_are_said_at_powers_of_two() {
        let mut st = inputs();
        let late = [verdict(InputKind::GnssVelocity, Outcome::Late)];
        let said: Vec<bool> = (0..4).map(|_| book(&mut st, &late, 0, 0.25).is_some()).collect();
        assert_eq!(said, [true, true, false, true]);
        assert_eq!(st[GNSS].late, 4);
        assert!(book(&mut st, &late, 0, 0.25).is_none());
        let refused = [verdict(InputKind::GnssVelocity, Outcome::Refused(Rejection::Refused(EstimateError::InnovationCovarianceNotPd)))];
        assert_eq!(book(&mut st, &refused, 4, 0.25).as_deref(), Some("the estimator refused a step (4 so far; state kept)"));
        assert_eq!(book(&mut st, &refused, 5, 0.25), None);
        assert_eq!(book(&mut st, &[verdict(InputKind::Ins, Outcome::Accepted)], 8, 0.25), None, "an accepted input says nothing");
    }

    #[test]
    fn the_latency_percentiles_come_from_the_window() {
        let mut l = Latency::default();
        assert_eq!(l.percentiles(), None);
        l.us.extend((1..=100).map(f64::from));
        assert_eq!(l.percentiles(), Some([51.0, 99.0, 100.0]));
    }
}
