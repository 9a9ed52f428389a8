//! The simulator log: JSON Lines, self-describing and versioned (schema `nav_correction.simlog`,
//! version 1). Line 1 is a [`LogHeader`] (schema, version, seed, rates, the full scenario);
//! every further line is one [`Record`], `{"kind": …, …}`, in the order a live system would see
//! them (sensor samples at their arrival time; each carries its measurement stamp).
//!
//! Record kinds (all SI, ENU, REP-103):
//! - `truth` — true navigation ([`TruthSample`]) and the true INS errors ([`InsErrorState`]);
//! - `ins` — the INS solution = truth + errors ([`InsSample`]);
//! - `precession` — gyro precession angles δ, λ, ϑ after pick-off noise and quantisation;
//! - `diss`, `gnss_velocity`, `gnss_fix` — external sensors (see `sim::sensors`).
//!
//! [`LogWriter`] streams to a temporary file beside the target and renames it into place on
//! [`LogWriter::finish`], so a failed run leaves nothing half-written. [`LogReader`] checks the
//! header and yields records one at a time (bounded memory).

use super::ins_errors::InsErrorState;
use super::sensors::LatentGnssVelocity;
use super::trajectory::TruthSample;
use crate::measure::{DissSample, GnssFixSample, Input};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use thiserror::Error;

pub const SCHEMA: &str = "nav_correction.simlog";
pub const VERSION: u32 = 1;

#[derive(Debug, Error)]
pub enum LogError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}:{line}: {message}")]
    Format { path: String, line: usize, message: String },
}

/// First line of every log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogHeader {
    pub schema: String,
    pub version: u32,
    pub seed: u64,
    pub truth_rate_hz: f64,
    pub duration_s: f64,
    /// The scenario as run (after command-line overrides), for replay and provenance.
    pub scenario: serde_json::Value,
}

pub use crate::measure::{InsSample, PrecessionSample};

/// One log line after the header. Serialised with the variant name in `kind`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Record {
    Truth {
        nav: TruthSample,
        errors: InsErrorLog,
    },
    Ins(InsSample),
    Precession(PrecessionSample),
    Diss(DissSample),
    /// With its `available_s` (the simulator's release time); lines are in arrival order anyway.
    GnssVelocity(LatentGnssVelocity),
    GnssFix(GnssFixSample),
}

impl Record {
    /// When the record reached a receiver, s: its stamp, a GNSS velocity's release time.
    pub fn arrival_s(&self) -> f64 {
        match self {
            Record::Truth { nav, .. } => nav.t_s,
            Record::Ins(i) => i.t_s,
            Record::Precession(p) => p.t_s,
            Record::Diss(d) => d.stamp_s,
            Record::GnssVelocity(g) => g.available_s,
            Record::GnssFix(f) => f.stamp_s,
        }
    }

    /// [`Record::arrival_s`] in whole nanoseconds, rounded as a message stamp rounds it (whole
    /// seconds, then the fraction), so a record received at its stamp has exactly its stamp's
    /// nanoseconds; 0 before the epoch or for what is not a time.
    pub fn arrival_ns(&self) -> u64 {
        let t_s = self.arrival_s();
        if !(t_s.is_finite() && t_s > 0.0 && t_s < 1.8e10) {
            return 0;
        }
        let sec = t_s.floor();
        sec as u64 * 1_000_000_000 + ((t_s - sec) * 1e9).round() as u64
    }

    /// The pipeline input this record carries (truth carries none): the one conversion from a
    /// log record to an input, shared by `navc replay`, the benchmarks and the tests.
    pub fn input(&self) -> Option<Input> {
        Some(match self {
            Record::Truth { .. } => return None,
            Record::Ins(i) => Input::Ins(*i),
            Record::Precession(p) => Input::Precession(*p),
            Record::Diss(d) => Input::Diss(*d),
            Record::GnssVelocity(g) => Input::GnssVelocity(g.sample),
            Record::GnssFix(f) => Input::GnssFix(*f),
        })
    }
}

/// True INS error state as stored: `x` in the order of `ins_errors::STATE_NAMES`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InsErrorLog {
    pub x: [f64; 7],
    pub drift_rps: [f64; 3],
    pub accel_error_mps2: [f64; 2],
}

impl From<&InsErrorState> for InsErrorLog {
    fn from(s: &InsErrorState) -> Self {
        InsErrorLog { x: std::array::from_fn(|i| s.x[i]), drift_rps: s.drift_rps, accel_error_mps2: s.accel_error_mps2 }
    }
}

/// Streaming writer.
pub struct LogWriter {
    out: BufWriter<File>,
    tmp: PathBuf,
    target: PathBuf,
    line: Vec<u8>,
    records: u64,
}

impl LogWriter {
    pub fn create(target: &Path, header: &LogHeader) -> Result<Self, LogError> {
        let io = |source| LogError::Io { path: target.display().to_string(), source };
        // A device or pipe (e.g. /dev/null) is written directly: renaming a file over it would
        // replace the device node.
        let special = std::fs::metadata(target).map(|m| !m.is_file()).unwrap_or(false);
        let (file, tmp) = if special {
            (std::fs::OpenOptions::new().write(true).open(target).map_err(io)?, PathBuf::new())
        } else {
            let name = target.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_else(|| "log".into());
            let tmp = target.with_file_name(format!(".{name}.partial"));
            (File::create(&tmp).map_err(io)?, tmp)
        };
        let mut w = LogWriter {
            out: BufWriter::with_capacity(1 << 20, file),
            tmp,
            target: target.to_path_buf(),
            line: Vec::with_capacity(512),
            records: 0,
        };
        w.write_json(header)?;
        Ok(w)
    }

    fn write_json<T: Serialize>(&mut self, v: &T) -> Result<(), LogError> {
        self.line.clear();
        serde_json::to_writer(&mut self.line, v).map_err(|e| LogError::Format {
            path: self.target.display().to_string(),
            line: self.records as usize + 1,
            message: e.to_string(),
        })?;
        self.line.push(b'\n');
        self.out.write_all(&self.line).map_err(|source| LogError::Io { path: self.tmp.display().to_string(), source })
    }

    pub fn write(&mut self, r: &Record) -> Result<(), LogError> {
        self.records += 1;
        self.write_json(r)
    }

    pub fn records(&self) -> u64 {
        self.records
    }

    /// Flush and move the finished log into place.
    pub fn finish(mut self) -> Result<u64, LogError> {
        let io = |p: &Path, source| LogError::Io { path: p.display().to_string(), source };
        self.out.flush().map_err(|e| io(&self.target, e))?;
        if self.tmp.as_os_str().is_empty() {
            return Ok(self.records); // written straight to a device or pipe
        }
        self.out.get_ref().sync_all().map_err(|e| io(&self.tmp, e))?;
        std::fs::rename(&self.tmp, &self.target).map_err(|e| io(&self.target, e))?;
        let n = self.records;
        self.tmp = PathBuf::new(); // nothing left to clean up
        Ok(n)
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        // an unfinished log is removed: nothing half-written stays behind
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Streaming reader.
pub struct LogReader {
    lines: std::io::Lines<BufReader<File>>,
    path: String,
    line: usize,
    header: LogHeader,
}

impl LogReader {
    pub fn open(path: &Path) -> Result<Self, LogError> {
        let p = path.display().to_string();
        let file = File::open(path).map_err(|source| LogError::Io { path: p.clone(), source })?;
        let mut lines = BufReader::new(file).lines();
        let first = lines
            .next()
            .ok_or_else(|| LogError::Format { path: p.clone(), line: 1, message: "empty log".into() })?
            .map_err(|source| LogError::Io { path: p.clone(), source })?;
        let header: LogHeader = serde_json::from_str(&first).map_err(|e| LogError::Format {
            path: p.clone(),
            line: 1,
            message: format!("not a simulator log header: {e}"),
        })?;
        if header.schema != SCHEMA {
            return Err(LogError::Format { path: p, line: 1, message: format!("schema `{}`, expected `{SCHEMA}`", header.schema) });
        }
        if header.version != VERSION {
            return Err(LogError::Format {
                path: p,
                line: 1,
                message: format!("version {} is not supported (this reader reads {VERSION})", header.version),
            });
        }
        Ok(LogReader { lines, path: p, line: 1, header })
    }

    pub fn header(&self) -> &LogHeader {
        &self.header
    }
}

impl Iterator for LogReader {
    type Item = Result<Record, LogError>;
    fn next(&mut self) -> Option<Self::Item> {
        let line = self.lines.next()?;
        self.line += 1;
        Some(match line {
            Err(source) => Err(LogError::Io { path: self.path.clone(), source }),
            Ok(text) => serde_json::from_str(&text).map_err(|e| LogError::Format {
                path: self.path.clone(),
                line: self.line,
                message: e.to_string(),
            }),
        })
    }
}
