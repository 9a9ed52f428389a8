//! The stamp-ordered input buffer of the delayed fusion horizon: inputs wait here until the
//! horizon passes their stamp, released in (stamp to the µs, rank, arrival) order, with each
//! source's recent stamps remembered to drop exact duplicates.

use super::STAMP_TOL_S;
use crate::aid::{AidId, AidSample};
use crate::measure::InsSample;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};

/// Inputs held at most (aids piling up while no INS arrives are shed beyond it).
pub const MAX_QUEUED: usize = 100_000;
/// Recent stamps remembered per source for duplicate detection.
const RECENT: usize = 32;

/// What waits for the horizon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Buffered {
    Ins(InsSample),
    Aid(AidSample),
}

impl Buffered {
    pub fn stamp_s(&self) -> f64 {
        match self {
            Buffered::Ins(i) => i.t_s,
            Buffered::Aid(a) => a.stamp_s(),
        }
    }

    /// The kind of input it is (for its verdict).
    pub fn kind(&self) -> super::InputKind {
        match self {
            Buffered::Ins(_) => super::InputKind::Ins,
            Buffered::Aid(a) => super::InputKind::of_aid(a.id()),
        }
    }

    /// Tie-break at equal stamps, independent of arrival: INS first, then the aids in order.
    fn rank(&self) -> u8 {
        match self {
            Buffered::Ins(_) => 0,
            Buffered::Aid(a) => 1 + a.id().index() as u8,
        }
    }
}

struct Queued {
    stamp: f64,
    /// The stamp in whole [`STAMP_TOL_S`]: the order key, so that one instant written two ways
    /// (0.8 and 0.7999999999999999) is one instant here too and the rank decides.
    tick: i64,
    rank: u8,
    seq: u64,
    item: Buffered,
}

impl PartialEq for Queued {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Queued {
    // min-heap by (stamp to the µs, rank, arrival order)
    fn cmp(&self, o: &Self) -> Ordering {
        o.tick.cmp(&self.tick).then(o.rank.cmp(&self.rank)).then(o.seq.cmp(&self.seq))
    }
}

/// The buffer, the newest released stamp, and the duplicate memory.
pub struct ObsBuffer {
    heap: BinaryHeap<Queued>,
    seq: u64,
    released_s: f64,
    recent_ins: VecDeque<f64>,
    recent_aid: [VecDeque<f64>; AidId::ALL.len()],
}

impl Default for ObsBuffer {
    fn default() -> Self {
        ObsBuffer {
            heap: BinaryHeap::new(),
            seq: 0,
            released_s: f64::NEG_INFINITY,
            recent_ins: VecDeque::new(),
            recent_aid: Default::default(),
        }
    }
}

fn remember(recent: &mut VecDeque<f64>, stamp: f64) -> bool {
    if recent.contains(&stamp) {
        return false;
    }
    if recent.len() == RECENT {
        recent.pop_front();
    }
    recent.push_back(stamp);
    true
}

impl ObsBuffer {
    /// The newest stamp released to the estimator (−∞ before the first).
    pub fn released_s(&self) -> f64 {
        self.released_s
    }

    /// Older than (or at) the horizon already released: too late for the estimator.
    pub fn is_late(&self, stamp_s: f64) -> bool {
        stamp_s <= self.released_s
    }

    /// `false` when this INS stamp was taken already (an exact duplicate); remembers it.
    pub fn first_ins_at(&mut self, stamp_s: f64) -> bool {
        remember(&mut self.recent_ins, stamp_s)
    }

    /// `false` when this source's stamp was taken already; remembers it.
    pub fn first_aid_at(&mut self, id: AidId, stamp_s: f64) -> bool {
        remember(&mut self.recent_aid[id.index()], stamp_s)
    }

    pub fn len(&self) -> usize {
        self.heap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    /// Queue an input (its stamp finite: checked on entry).
    pub fn push(&mut self, item: Buffered) {
        self.seq += 1;
        let stamp = item.stamp_s();
        // `as` saturates beyond ±9.2e12 s
        let tick = (stamp / STAMP_TOL_S).round() as i64;
        self.heap.push(Queued { stamp, tick, rank: item.rank(), seq: self.seq, item });
    }

    /// Beyond [`MAX_QUEUED`], the oldest input, taken out unprocessed (it moves the horizon).
    pub fn shed(&mut self) -> Option<Buffered> {
        if self.heap.len() <= MAX_QUEUED {
            return None;
        }
        let q = self.heap.pop()?;
        self.released_s = q.stamp;
        Some(q.item)
    }

    /// The next input stamped at or before `horizon_s` (to [`STAMP_TOL_S`]), released.
    pub fn pop_ready(&mut self, horizon_s: f64) -> Option<Buffered> {
        if self.heap.peek()?.stamp > horizon_s + STAMP_TOL_S {
            return None;
        }
        self.pop_any()
    }

    /// The next input whatever its stamp (the end of a stream), released.
    pub fn pop_any(&mut self) -> Option<Buffered> {
        let q = self.heap.pop()?;
        self.released_s = q.stamp;
        Some(q.item)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::{DissSample, GnssVelocitySample};

    fn ins(t_s: f64) -> Buffered {
        Buffered::Ins(crate::measure::test_ins(t_s))
    }

    fn gnss(stamp_s: f64) -> Buffered {
        Buffered::Aid(AidSample::GnssVelocity(GnssVelocitySample { stamp_s, vel_enu_mps: [0.0; 3], covariance_m2ps2: [0.0; 9] }))
    }

    fn diss(stamp_s: f64) -> Buffered {
        Buffered::Aid(AidSample::Diss(DissSample {
            stamp_s,
            ground_speed_mps: 100.0,
            drift_angle_rad: 0.0,
            speed_std_mps: 0.1,
            drift_angle_std_rad: 1e-3,
        }))
    }

    #[test]
    fn one_instant_written_two_ways_is_released_in_rank_order_not_arrival_order() {
        let mut b = ObsBuffer::default();
        b.push(diss(0.8));
        b.push(gnss(0.7999999999999999));
        b.push(ins(0.8000000000000001));
        let order: Vec<_> = std::iter::from_fn(|| b.pop_ready(0.8)).map(|x| x.rank()).collect();
        assert_eq!(order, [0, 1, 2]);
        assert_eq!(b.released_s(), 0.8);
    }

    #[test]
    fn nothing_newer_than_the_horizon_is_released_and_equal_ranks_keep_arrival_order() {
        let mut b = ObsBuffer::default();
        b.push(gnss(2.0));
        b.push(gnss(1.0));
        b.push(gnss(1.0));
        assert!(b.pop_ready(0.5).is_none());
        assert_eq!(b.pop_ready(1.5).map(|x| x.stamp_s()), Some(1.0));
        assert_eq!(b.pop_ready(1.5).map(|x| x.stamp_s()), Some(1.0));
        assert!(b.pop_ready(1.5).is_none());
        assert!(b.is_late(1.0) && !b.is_late(1.5));
        assert_eq!(b.pop_any().map(|x| x.stamp_s()), Some(2.0));
    }

    #[test]
    fn duplicates_are_per_source_and_the_memory_is_bounded() {
        let mut b = ObsBuffer::default();
        assert!(b.first_aid_at(AidId::Diss, 1.0));
        assert!(!b.first_aid_at(AidId::Diss, 1.0));
        assert!(b.first_aid_at(AidId::GnssVelocity, 1.0), "another source's stamp is not a duplicate");
        assert!(b.first_ins_at(1.0) && !b.first_ins_at(1.0));
        for k in 0..RECENT {
            b.first_ins_at(10.0 + k as f64);
        }
        assert!(b.first_ins_at(1.0), "forgotten after {RECENT} newer stamps");
    }

    #[test]
    fn beyond_the_cap_the_oldest_is_shed_and_moves_the_horizon() {
        let mut b = ObsBuffer::default();
        for k in 0..=MAX_QUEUED {
            b.push(gnss(k as f64));
        }
        assert_eq!(b.shed().map(|x| x.stamp_s()), Some(0.0));
        assert_eq!(b.released_s(), 0.0);
        assert!(b.shed().is_none());
    }
}
