//! `bench validate SUITE`: parses and checks a suite without running it.

use super::load;
use crate::{exit, suite};
use std::path::Path;

/// The estimated wall time over which `bench validate` measures this host by default (s):
/// the few seconds a calibration takes are then a small part of planning the suite.
pub const CALIBRATE_OVER_S: f64 = 600.0;

/// Whether `bench validate` measures this host before estimating ([`suite::calibrate`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Calibrate {
    /// When the estimate from the recorded rates is over [`CALIBRATE_OVER_S`] and some
    /// learner of the suite has a recorded rate.
    Auto,
    /// Always (`--calibrate`).
    Always,
    /// Never (`--no-calibrate`): the recorded rates as they are.
    Never,
}

/// The line `bench validate` prints for a suite that is fine. Where `calibrate` says so, its
/// training estimate is scaled by this host's speed, measured first ([`suite::calibrate`]).
pub fn validate(path: &Path, calibrate: Calibrate) -> anyhow::Result<String> {
    let s = load(path)?;
    let cells = suite::cells(&s.suite).len();
    let recorded = suite::workload::estimate(&s.suite);
    let kinds = suite::workload::learner_kinds(&s.suite);
    let rated = kinds.iter().any(|k| suite::rates::rate(k).is_some());
    let measure = match calibrate {
        Calibrate::Always => true,
        Calibrate::Auto => rated && recorded.seconds > CALIBRATE_OVER_S,
        Calibrate::Never => false,
    };
    let work = if measure {
        let host = suite::calibrate::measure(&kinds)?;
        suite::workload::estimate_on(&s.suite, &host)
    } else {
        recorded
    };
    Ok(format!(
        "{}: ok: suite `{}`, {} methods x {} seeds = {cells} cells\n{}",
        path.display(),
        s.suite.name,
        s.suite.methods.len(),
        s.suite.seeds.len(),
        work
    ))
}

/// `bench validate`.
pub fn cmd(path: &Path, calibrate: Calibrate) -> anyhow::Result<i32> {
    println!("{}", validate(path, calibrate)?);
    Ok(exit::OK)
}
