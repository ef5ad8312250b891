//! `metrics.csv`: one [`Row`] per evaluation of one spec by one agent, written and read back
//! through [`Csv`] (`report` recomputes its tables and `--replot` redraws figures from it).

use std::path::Path;

use agent::eval::EvalRecord;
use serde::{Deserialize, Serialize};

use crate::Failure;
use crate::runfs::{self, Csv};

/// One row of `metrics.csv`: one evaluation of one spec by one agent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Which agent (`curriculum`, `no-curriculum`, `baseline`, …).
    pub agent: String,
    /// The seed of the run.
    pub seed: u64,
    /// The evaluation.
    #[serde(flatten)]
    pub rec: EvalRecord,
}

/// The column names of `metrics.csv` (stable).
pub const METRIC_COLUMNS: [&str; 9] = [
    "agent",
    "seed",
    "step",
    "spec",
    "sampled",
    "exact",
    "normalised",
    "optimum",
    "random",
];

/// Writes rows as `metrics.csv` (atomically).
pub fn write_metrics(path: &Path, rows: &[Row]) -> Result<(), Failure> {
    let mut csv = Csv::new(&METRIC_COLUMNS);
    for r in rows {
        csv.push(vec![
            r.agent.clone(),
            r.seed.to_string(),
            r.rec.step.to_string(),
            r.rec.spec.clone(),
            runfs::f(r.rec.sampled),
            runfs::f(r.rec.exact),
            runfs::f(r.rec.normalised),
            runfs::f(r.rec.optimum),
            runfs::f(r.rec.random),
        ]);
    }
    csv.write(path)?;
    Ok(())
}

/// Reads `metrics.csv` back (for `report`).
pub fn read_metrics(path: &Path) -> Result<Vec<Row>, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::input(format!("error: cannot read {}: {e}", path.display())))?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let cells = runfs::csv_cells(line);
        let bad = || {
            Failure::input(format!(
                "error: {}:{}: malformed row",
                path.display(),
                i + 1
            ))
        };
        if cells.len() != METRIC_COLUMNS.len() {
            return Err(bad());
        }
        let num = |j: usize| cells[j].parse::<f64>().map_err(|_| bad());
        rows.push(Row {
            agent: cells[0].clone(),
            seed: cells[1].parse().map_err(|_| bad())?,
            rec: EvalRecord {
                step: cells[2].parse().map_err(|_| bad())?,
                spec: cells[3].clone(),
                sampled: num(4)?,
                exact: num(5)?,
                normalised: num(6)?,
                optimum: num(7)?,
                random: num(8)?,
            },
        });
    }
    Ok(rows)
}

/// Tags evaluations with an agent name and seed.
pub fn rows_of(agent: &str, seed: u64, recs: Vec<EvalRecord>) -> Vec<Row> {
    recs.into_iter()
        .map(|rec| Row {
            agent: agent.to_string(),
            seed,
            rec,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_round_trip_through_csv() {
        let dir = tempfile::tempdir().unwrap();
        let rows = vec![Row {
            agent: "curriculum".into(),
            seed: 3,
            rec: EvalRecord {
                step: 5,
                spec: "o1 | o2, x".into(),
                sampled: 1.5,
                exact: 2.25,
                normalised: 0.5,
                optimum: 3.0,
                random: 1.0,
            },
        }];
        let p = dir.path().join("metrics.csv");
        write_metrics(&p, &rows).unwrap();
        assert_eq!(read_metrics(&p).unwrap(), rows);
    }
}
