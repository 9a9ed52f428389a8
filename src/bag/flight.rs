//! A simulated flight as a bag: what `platform_sim` publishes (the inputs, `/sim/truth`,
//! `/clock`), each message received when the simulator releases it, so a bag is the common
//! currency of the node, the simulator and `navc`.

use super::write::{BagWriter, Qos, TopicId};
use super::BagError;
use crate::sim::log::Record;
use crate::wire::convert;
use crate::wire::msg::*;

pub struct FlightBag {
    w: BagWriter,
    frame_id: String,
    child_frame_id: String,
    ins: TopicId,
    gnss: TopicId,
    diss: TopicId,
    precession: TopicId,
    fix: TopicId,
    truth: TopicId,
    clock: TopicId,
}

impl FlightBag {
    /// A bag at `dir` with the simulator's topics and frames (`map`, `base_link` by default).
    pub fn create(dir: &std::path::Path, frame_id: &str, child_frame_id: &str) -> Result<FlightBag, BagError> {
        let mut w = BagWriter::create(dir)?;
        Ok(FlightBag {
            ins: w.add_topic::<InsSolution>("/ins/solution", Qos::NODE)?,
            gnss: w.add_topic::<TwistWithCovarianceStamped>("/gnss/velocity", Qos::NODE)?,
            diss: w.add_topic::<DopplerVelocity>("/doppler/velocity", Qos::NODE)?,
            precession: w.add_topic::<PrecessionAngles>("/gyro/precession_angles", Qos::NODE)?,
            fix: w.add_topic::<NavSatFix>("/gnss/fix", Qos::NODE)?,
            truth: w.add_topic::<SimTruth>("/sim/truth", Qos::NODE)?,
            clock: w.add_topic::<Clock>("/clock", Qos::CLOCK)?,
            w,
            frame_id: frame_id.into(),
            child_frame_id: child_frame_id.into(),
        })
    }

    /// One simulator record, received at its release time; a truth record also ticks `/clock`.
    pub fn record(&mut self, r: &Record) -> Result<(), BagError> {
        let t_ns = r.arrival_ns();
        let (f, b) = (self.frame_id.as_str(), self.child_frame_id.as_str());
        match r {
            Record::Truth { nav, errors } => {
                self.w.write(self.clock, t_ns, &Clock { clock: Time::from_secs_f64(nav.t_s).unwrap_or_default() })?;
                self.w.write(self.truth, t_ns, &convert::truth_msg(nav, errors, f))
            }
            Record::Ins(i) => self.w.write(self.ins, t_ns, &convert::ins_msg(i, f)),
            Record::Precession(p) => self.w.write(self.precession, t_ns, &convert::precession_msg(p, b)),
            Record::Diss(d) => self.w.write(self.diss, t_ns, &convert::diss_msg(d, b)),
            Record::GnssVelocity(g) => self.w.write(self.gnss, t_ns, &convert::gnss_msg(&g.sample, f)),
            Record::GnssFix(x) => self.w.write(self.fix, t_ns, &convert::fix_msg(x, f)),
        }
    }

    pub fn finish(self) -> Result<u64, BagError> {
        self.w.finish()
    }
}
