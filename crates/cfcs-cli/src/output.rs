//! CSV files of a run: one row per episode, one row per interval.

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;

use cfcs_experiment::experiment::RunResult;

/// Writes `rows` as a CSV file with a header (the fields' names).
pub fn write_rows<T: Serialize>(path: &Path, rows: &[T]) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))?;
    for r in rows {
        w.serialize(r)?;
    }
    w.flush()?;
    Ok(())
}

/// Writes `PREFIX_episodes.csv` and `PREFIX_intervals.csv` (or `episodes.csv` and
/// `intervals.csv` with an empty prefix) into `dir`.
pub fn write_run_csvs(dir: &Path, prefix: &str, run: &RunResult) -> Result<()> {
    let name = |what: &str| {
        if prefix.is_empty() {
            dir.join(format!("{what}.csv"))
        } else {
            dir.join(format!("{prefix}_{what}.csv"))
        }
    };
    write_rows(&name("episodes"), &run.episodes)?;
    write_rows(&name("intervals"), &run.intervals)?;
    Ok(())
}

/// Reads back an interval CSV.
pub fn read_intervals(path: &Path) -> Result<Vec<cfcs_experiment::experiment::IntervalRow>> {
    let mut r =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(r.deserialize().collect::<Result<_, _>>()?)
}
