//! The outage forecaster's hooks: history from the aided estimate; an outage starts when the
//! mode leaves the aided ones for INS only (at the last aided estimate's stamp: no prediction
//! has run since); the autonomous mode supersedes it; while INS only, it corrects the output.

use super::{conditions, Mode, STAMP_TOL_S};
use crate::estimate::Gaussian;
use crate::forecast::{Bridging, BridgingConfig, Forecaster, CORRECTED};
use crate::measure::InsSample;
use crate::model::platform::PLATFORM11_STATES as N;
use crate::model::{Discretisation, Platform11};
use nalgebra::{SMatrix, SVector};

/// The forecaster and the mode it last saw (to catch the start of an outage).
pub struct Bridge {
    pub forecaster: Forecaster,
    last_mode: Mode,
}

impl Bridge {
    pub fn new(cfg: BridgingConfig, method: Bridging) -> Self {
        Bridge { forecaster: Forecaster::new(cfg, method), last_mode: Mode::InsOnly }
    }

    /// At each released INS sample `ins` (`prev` the one before), in mode `mode`, with the
    /// estimate `e` as the horizon has it.
    pub fn on_ins(
        &mut self,
        mode: Mode,
        e: &Gaussian<N>,
        prev: Option<&InsSample>,
        ins: &InsSample,
        model: &Platform11,
        disc: Discretisation,
    ) {
        match mode {
            m if m.is_aided() => {
                let x: [f64; N] = std::array::from_fn(|k| e.x[k]);
                // the conditions at the estimate's stamp (the last fusion), not at this INS
                let at = match prev {
                    Some(p) if p.t_s < ins.t_s && e.t_s >= p.t_s - STAMP_TOL_S && e.t_s < ins.t_s => p.interpolate(ins, e.t_s),
                    _ => *ins,
                };
                self.forecaster.observe(e.t_s, &x, conditions(&at, &e.x, model), at.specific_force_enu_mps2[2], model, disc);
            }
            Mode::InsOnly if self.last_mode.is_aided() => self.forecaster.start_outage(e.t_s),
            Mode::Autonomous => self.forecaster.cancel_outage(),
            _ => {}
        }
        if mode == Mode::InsOnly {
            // the INS keeps measuring: a model with measured arguments integrates them
            self.forecaster.outage_step(ins.t_s, conditions(ins, &e.x, model), ins.specific_force_enu_mps2[2], model, disc);
        }
        self.last_mode = mode;
        self.forecaster.poll(ins.t_s);
    }

    /// The output's errors `x` (σ from `p`) with the forecast of what the model misses added, in
    /// the mode where it applies (INS only).
    pub fn correct(&self, mode: Mode, t_s: f64, x: &mut SVector<f64, N>, p: &SMatrix<f64, N, N>, model: &Platform11) {
        if mode != Mode::InsOnly {
            return;
        }
        let std = CORRECTED.map(|i| p[(i, i)].max(0.0).sqrt());
        if let Some(d) = self.forecaster.correction(t_s, model.earth_radius_m(), &std) {
            for (c, &i) in CORRECTED.iter().enumerate() {
                x[i] += d[c];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::PlatformParams;

    fn ins(t_s: f64) -> InsSample {
        crate::measure::test_ins(t_s)
    }

    #[test]
    fn an_outage_starts_only_when_an_aided_mode_ends_and_nothing_corrects_outside_ins_only() {
        let m = Platform11::new(PlatformParams::default()).unwrap();
        let mut b = Bridge::new(BridgingConfig::default(), Bridging::Gmdh);
        let e: Gaussian<N> = Gaussian { t_s: 0.0, x: SVector::zeros(), p: SMatrix::identity() };
        for k in 0..10 {
            let e = Gaussian { t_s: k as f64, ..e.clone() };
            b.on_ins(Mode::Gnss, &e, Some(&ins(k as f64 - 1.0)), &ins(k as f64), &m, Discretisation::Taylor4);
        }
        assert_eq!(b.last_mode, Mode::Gnss);
        let mut x = SVector::<f64, N>::zeros();
        b.correct(Mode::Gnss, 10.0, &mut x, &e.p, &m);
        assert_eq!(x, SVector::<f64, N>::zeros(), "aided: the estimate corrects");
        b.on_ins(Mode::InsOnly, &e, None, &ins(10.0), &m, Discretisation::Taylor4);
        assert_eq!(b.last_mode, Mode::InsOnly);
        // too little history for a model: the prediction alone
        b.correct(Mode::InsOnly, 11.0, &mut x, &e.p, &m);
        assert_eq!(x, SVector::<f64, N>::zeros());
    }
}
