//! What each figure draws, from every sample (statistics use them all), and the decimation that
//! keeps a drawn series small: per pixel column, the minimum and the maximum, in time order.

use super::{match_stamps, Flight, NavPoint};

/// East and north of one quantity at the stamps `t_s`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Axes {
    pub t_s: Vec<f64>,
    pub e: Vec<f64>,
    pub n: Vec<f64>,
}

impl Axes {
    fn with_capacity(n: usize) -> Self {
        Axes { t_s: Vec::with_capacity(n), e: Vec::with_capacity(n), n: Vec::with_capacity(n) }
    }

    fn push(&mut self, t: f64, e: f64, n: f64) {
        self.t_s.push(t);
        self.e.push(e);
        self.n.push(n);
    }
}

/// The error of the corrected navigation against the truth at the stamps they share (exact
/// stamps within `STAMP_TOL_S`, no interpolation), the raw INS error at the same stamps (NaN
/// where no INS sample shares the stamp), and the published 1σ.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ErrorSeries {
    /// Stamps of the corrected samples that have a truth sample.
    pub t_s: Vec<f64>,
    pub corrected: Axes,
    /// `None` without any INS in the input.
    pub raw: Option<Axes>,
    /// The filter's 1σ, at its own stamps; `None` when nothing publishes one.
    pub sigma: Option<Axes>,
    /// Where the σ comes from, or that none is published.
    pub sigma_note: String,
}

fn wrap_pi(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w.is_finite() {
        w
    } else {
        a
    }
}

/// The corrected/truth stamp pairs and, per pair, the INS index sharing the stamp.
fn triples(f: &Flight) -> Vec<(usize, usize, Option<usize>)> {
    let ct: Vec<f64> = f.corrected.iter().map(|c| c.t_s).collect();
    let tt: Vec<f64> = f.truth.iter().map(|t| t.t_s).collect();
    let it: Vec<f64> = f.ins.iter().map(|t| t.t_s).collect();
    let ct_pairs = match_stamps(&ct, &tt);
    let mut ins_of_truth = vec![None; tt.len()];
    for (ti, ii) in match_stamps(&tt, &it) {
        ins_of_truth[ti] = Some(ii);
    }
    ct_pairs.into_iter().map(|(c, t)| (c, t, ins_of_truth[t])).collect()
}

/// Velocity errors (corrected − truth, INS − truth), m/s, with the σ of `velocity_covariance`.
pub fn velocity_errors(f: &Flight) -> ErrorSeries {
    let tr = triples(f);
    let mut s = ErrorSeries { corrected: Axes::with_capacity(tr.len()), ..Default::default() };
    let mut raw = Axes::with_capacity(if f.ins.is_empty() { 0 } else { tr.len() });
    for &(c, t, i) in &tr {
        let (c, t) = (&f.corrected[c], &f.truth[t]);
        s.t_s.push(c.t_s);
        s.corrected.push(c.t_s, c.vel_e_mps - t.vel_e_mps, c.vel_n_mps - t.vel_n_mps);
        let i = i.map(|i| &f.ins[i]);
        raw.push(c.t_s, i.map_or(f64::NAN, |i| i.vel_e_mps - t.vel_e_mps), i.map_or(f64::NAN, |i| i.vel_n_mps - t.vel_n_mps));
    }
    s.raw = (!f.ins.is_empty()).then_some(raw);
    let mut sigma = Axes::with_capacity(f.corrected.len());
    for c in &f.corrected {
        let sd = |v: f64| if v >= 0.0 { v.sqrt() } else { f64::NAN };
        sigma.push(c.t_s, sd(c.vel_var_e_m2ps2), sd(c.vel_var_n_m2ps2));
    }
    s.sigma = (!f.corrected.is_empty()).then_some(sigma);
    s.sigma_note = "±3σ: CorrectedNavigation.velocity_covariance (east, north variances) of each corrected sample".into();
    s
}

/// East/north metres of `a − b` on the sphere of radius `r_m` (at `b`'s latitude).
fn position_diff_m(a: &NavPoint, b_lat: f64, b_lon: f64, r_m: f64) -> (f64, f64) {
    (wrap_pi(a.lon_rad - b_lon) * r_m * b_lat.cos(), (a.lat_rad - b_lat) * r_m)
}

/// Position errors (corrected − truth, INS − truth), m east and north, with the σ of the error
/// estimates' dlat/dlon states (at the estimates' stamps) when they have them.
pub fn position_errors(f: &Flight) -> ErrorSeries {
    let tr = triples(f);
    let r = f.earth_radius_m;
    let mut s = ErrorSeries { corrected: Axes::with_capacity(tr.len()), ..Default::default() };
    let mut raw = Axes::with_capacity(if f.ins.is_empty() { 0 } else { tr.len() });
    for &(c, t, i) in &tr {
        let (c, t) = (&f.corrected[c], &f.truth[t]);
        let cp = NavPoint { t_s: c.t_s, lat_rad: c.lat_rad, lon_rad: c.lon_rad, vel_e_mps: 0.0, vel_n_mps: 0.0 };
        let (e, n) = position_diff_m(&cp, t.lat_rad, t.lon_rad, r);
        s.t_s.push(c.t_s);
        s.corrected.push(c.t_s, e, n);
        let (ie, in_) = i.map_or((f64::NAN, f64::NAN), |i| position_diff_m(&f.ins[i], t.lat_rad, t.lon_rad, r));
        raw.push(c.t_s, ie, in_);
    }
    s.raw = (!f.ins.is_empty()).then_some(raw);
    // σ at the estimates' stamps; the latitude for the east σ from the corrected sample in force
    let mut sigma = Axes::default();
    for e in &f.estimates {
        let Some([sd_lat, sd_lon]) = e.pos_std_rad else { continue };
        let k = f.corrected.partition_point(|c| c.t_s <= e.t_s);
        let lat = f.corrected.get(k.saturating_sub(1)).map_or(f64::NAN, |c| c.lat_rad);
        sigma.push(e.t_s, sd_lon * r * lat.cos(), sd_lat * r);
    }
    if sigma.t_s.is_empty() {
        s.sigma = None;
        s.sigma_note = "no σ published for the position: no error estimate with dlat/dlon states in the input".into();
    } else {
        s.sigma = Some(sigma);
        s.sigma_note = "±3σ: the error estimates' dlat/dlon std devs (ErrorEstimate.std_devs) at each estimate's stamp, in metres on the model's sphere; \
                        between estimates the output's position σ grows by prediction and is not published"
            .into();
    }
    s
}

/// One source's innovations, their σ, its NIS and which updates were gated.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceSeries {
    pub name: String,
    pub dim: usize,
    pub t_s: Vec<f64>,
    /// Per component.
    pub innovations: Vec<Vec<f64>>,
    pub innovation_std: Vec<Vec<f64>>,
    pub nis: Vec<f64>,
    pub gated: Vec<bool>,
}

/// Per source, in order of first appearance. Updates of another dimension than the source's
/// first are left out of the component series (they keep their NIS).
pub fn sources(f: &Flight) -> Vec<SourceSeries> {
    let mut out: Vec<SourceSeries> = f.sources.iter().map(|n| SourceSeries { name: n.clone(), ..Default::default() }).collect();
    for e in &f.estimates {
        let s = &mut out[e.source as usize];
        if s.t_s.is_empty() {
            s.dim = e.innovations.len();
            s.innovations = vec![Vec::new(); s.dim];
            s.innovation_std = vec![Vec::new(); s.dim];
        }
        s.t_s.push(e.t_s);
        s.nis.push(e.nis);
        s.gated.push(e.gated);
        for k in 0..s.dim {
            s.innovations[k].push(e.innovations.get(k).copied().unwrap_or(f64::NAN));
            s.innovation_std[k].push(e.innovation_std.get(k).copied().unwrap_or(f64::NAN));
        }
    }
    out
}

/// A cumulative count over time: (stamp, count after it).
pub type Cumulative = Vec<(f64, f64)>;

/// Gated updates per source, cumulative, from the estimates' `gated` flags.
pub fn gated_cumulative(f: &Flight) -> Vec<(String, Cumulative)> {
    let mut out: Vec<(String, Cumulative)> = f.sources.iter().map(|n| (n.clone(), Vec::new())).collect();
    let mut n = vec![0u64; f.sources.len()];
    for e in f.estimates.iter().filter(|e| e.gated) {
        n[e.source as usize] += 1;
        out[e.source as usize].1.push((e.t_s, n[e.source as usize] as f64));
    }
    out
}

/// The node's counters by cause over time, per (source, cause) with any count, from /diagnostics.
pub fn diagnostic_counters(f: &Flight) -> Vec<(String, &'static str, Cumulative)> {
    let mut out: Vec<(String, &'static str, Cumulative)> = Vec::new();
    for d in &f.diagnostics {
        for (k, key) in super::AID_COUNTER_KEYS.iter().enumerate() {
            if !super::REJECTION_KEYS.contains(key) {
                continue;
            }
            let Some(v) = d.counters[k] else { continue };
            match out.iter_mut().find(|(s, c, _)| *s == d.source && c == key) {
                Some(e) => e.2.push((d.t_s, v as f64)),
                None => out.push((d.source.clone(), key, vec![(d.t_s, v as f64)])),
            }
        }
    }
    out.retain(|(_, _, v)| v.iter().any(|p| p.1 > 0.0));
    out
}

/// Min/max per column: `columns` equal time columns over `[t0, t1]`; each non-empty column gives
/// its minimum and its maximum sample (one point when they coincide), in time order. NaN samples
/// are left out. Every extreme of the series survives; a 1 h 100 Hz series drawn 900 columns wide
/// is 1 800 points.
pub fn envelope(t: &[f64], y: &[f64], t0: f64, t1: f64, columns: usize) -> Vec<(f64, f64)> {
    assert_eq!(t.len(), y.len(), "stamps and values pair up");
    let columns = columns.max(1);
    let width = (t1 - t0) / columns as f64;
    if t.len() <= 2 * columns || !(width > 0.0) {
        return t.iter().zip(y).filter(|(_, v)| !v.is_nan()).map(|(a, b)| (*a, *b)).collect();
    }
    let mut out = Vec::with_capacity(2 * columns);
    let col = |ts: f64| (((ts - t0) / width).floor().max(0.0) as usize).min(columns - 1);
    let mut k = 0;
    while k < t.len() {
        let c = col(t[k]);
        let (mut lo, mut hi): (Option<usize>, Option<usize>) = (None, None);
        while k < t.len() && col(t[k]) == c {
            if !y[k].is_nan() {
                if lo.is_none_or(|i| y[k] < y[i]) {
                    lo = Some(k);
                }
                if hi.is_none_or(|i| y[k] > y[i]) {
                    hi = Some(k);
                }
            }
            k += 1;
        }
        match (lo, hi) {
            (Some(a), Some(b)) if a == b => out.push((t[a], y[a])),
            (Some(a), Some(b)) => {
                let (first, second) = if a < b { (a, b) } else { (b, a) };
                out.push((t[first], y[first]));
                out.push((t[second], y[second]));
            }
            _ => {}
        }
    }
    out
}

/// Maximum per column (for a σ band drawn as an envelope that never hides a peak), in time order.
pub fn envelope_max(t: &[f64], y: &[f64], t0: f64, t1: f64, columns: usize) -> Vec<(f64, f64)> {
    assert_eq!(t.len(), y.len(), "stamps and values pair up");
    let columns = columns.max(1);
    let width = (t1 - t0) / columns as f64;
    if t.len() <= columns || !(width > 0.0) {
        return t.iter().zip(y).filter(|(_, v)| !v.is_nan()).map(|(a, b)| (*a, *b)).collect();
    }
    let col = |ts: f64| (((ts - t0) / width).floor().max(0.0) as usize).min(columns - 1);
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(columns);
    let mut k = 0;
    while k < t.len() {
        let c = col(t[k]);
        let mut best: Option<usize> = None;
        while k < t.len() && col(t[k]) == c {
            if !y[k].is_nan() && best.is_none_or(|i| y[k] > y[i]) {
                best = Some(k);
            }
            k += 1;
        }
        if let Some(i) = best {
            out.push((t[i], y[i]));
        }
    }
    out
}

/// Mean per bin: `bins` equal time bins over `[t0, t1]`, each non-empty one as (its centre, the
/// mean of its finite samples).
pub fn bin_mean(t: &[f64], y: &[f64], t0: f64, t1: f64, bins: usize) -> Vec<(f64, f64)> {
    assert_eq!(t.len(), y.len(), "stamps and values pair up");
    let bins = bins.max(1);
    let width = (t1 - t0) / bins as f64;
    if !(width > 0.0) {
        return Vec::new();
    }
    let mut sum = vec![(0.0, 0usize); bins];
    for (t, y) in t.iter().zip(y) {
        if y.is_finite() && (t0..=t1).contains(t) {
            let b = (((t - t0) / width).floor() as usize).min(bins - 1);
            sum[b].0 += y;
            sum[b].1 += 1;
        }
    }
    sum.iter().enumerate().filter(|(_, s)| s.1 > 0).map(|(b, s)| (t0 + (b as f64 + 0.5) * width, s.0 / s.1 as f64)).collect()
}

/// What each innovation component of a source is, with its unit (from the source's measurement
/// model in `aid`); `None` for a source the report does not know.
pub fn innovation_labels(source: &str, dim: usize) -> Vec<String> {
    let known: &[&str] = match source {
        "gnss_velocity" => &["east, m/s (INS − GNSS)", "north, m/s (INS − GNSS)"],
        "diss" => &["east, m/s (INS − DISS)", "north, m/s (INS − DISS)"],
        "gnss_fix" => &["latitude, rad (INS − fix)", "longitude, rad (INS − fix)"],
        _ => &[],
    };
    (0..dim)
        .map(|k| match known.get(k) {
            Some(l) if known.len() == dim => l.to_string(),
            _ if source == "precession" => format!("platform angle {}, rad", k + 1),
            _ => format!("component {} (unit not known to the report)", k + 1),
        })
        .collect()
}

/// Split a drawn series where consecutive stamps are further apart than `gap_s` (an outage is a
/// hole, not a straight line across it).
pub fn runs(points: &[(f64, f64)], gap_s: f64) -> Vec<&[(f64, f64)]> {
    let mut out = Vec::new();
    let mut start = 0;
    for k in 1..points.len() {
        if points[k].0 - points[k - 1].0 > gap_s {
            out.push(&points[start..k]);
            start = k;
        }
    }
    if start < points.len() {
        out.push(&points[start..]);
    }
    out
}
