//! `metrics.csv`: one [`Row`] per evaluation of one spec by one agent, written and read back
//! through [`Csv`] (`report` recomputes its tables and `--replot` redraws figures from it).

use std::path::Path;

use agent::score::record::EvalRecord;
use serde::{Deserialize, Serialize};

use crate::Failure;
use crate::files;
use crate::files::Csv;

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
            files::f(r.rec.sampled),
            files::f(r.rec.exact),
            files::f(r.rec.normalised),
            files::f(r.rec.optimum),
            files::f(r.rec.random),
        ]);
    }
    csv.write(path)?;
    Ok(())
}

/// Reads `metrics.csv` back (for `report`). Every row must be whole: a header other than
/// [`METRIC_COLUMNS`], a row with a wrong cell count, an unclosed quote, a cell that is not a
/// number where one is due, or a last row without its line end (a file cut mid-row) is an input
/// error naming the line; so is a file with no rows.
pub fn read_metrics(path: &Path) -> Result<Vec<Row>, Failure> {
    let text = files::read_text(path)?;
    let at =
        |line: usize, why: &str| Failure::input(format!("error: {}:{line}: {why}", path.display()));
    if text.is_empty() {
        return Err(Failure::input(format!(
            "error: {} is empty (not even its header): the run stopped before its first evaluation",
            path.display()
        )));
    }
    let n_lines = text.lines().count();
    if !text.ends_with('\n') {
        return Err(at(
            n_lines,
            "the last row has no line end: the file was cut short (truncated)",
        ));
    }
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, h)| h).unwrap_or_default();
    if header != METRIC_COLUMNS.join(",") {
        return Err(at(
            1,
            &format!(
                "the header is `{header}`, expected `{}`",
                METRIC_COLUMNS.join(",")
            ),
        ));
    }
    let mut rows = Vec::new();
    for (i, line) in lines {
        let line_no = i + 1;
        if line.matches('"').count() % 2 == 1 {
            return Err(at(line_no, "malformed row: an unclosed quote"));
        }
        let cells = files::csv_cells(line);
        if cells.len() != METRIC_COLUMNS.len() {
            return Err(at(
                line_no,
                &format!(
                    "malformed row: {} cells, expected {} ({})",
                    cells.len(),
                    METRIC_COLUMNS.len(),
                    METRIC_COLUMNS.join(",")
                ),
            ));
        }
        let bad = |j: usize| {
            at(
                line_no,
                &format!(
                    "malformed row: `{}` is not a valid `{}`",
                    cells[j], METRIC_COLUMNS[j]
                ),
            )
        };
        // Every score is finite; `sampled` alone may be NaN (no episodes were sampled).
        let num = |j: usize| {
            cells[j]
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() || (METRIC_COLUMNS[j] == "sampled" && x.is_nan()))
                .ok_or_else(|| bad(j))
        };
        rows.push(Row {
            agent: cells[0].clone(),
            seed: cells[1].parse().map_err(|_| bad(1))?,
            rec: EvalRecord {
                step: cells[2].parse().map_err(|_| bad(2))?,
                spec: cells[3].clone(),
                sampled: num(4)?,
                exact: num(5)?,
                normalised: num(6)?,
                optimum: num(7)?,
                random: num(8)?,
            },
        });
    }
    if rows.is_empty() {
        return Err(Failure::input(format!(
            "error: {} has its header and no rows: the run stopped (or is still running) before its first evaluation",
            path.display()
        )));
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

    fn error_of(text: &str) -> String {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("metrics.csv");
        std::fs::write(&p, text).unwrap();
        match read_metrics(&p) {
            Err(Failure::Input(m)) => m,
            other => panic!("{text:?}: {other:?}"),
        }
    }

    #[test]
    fn short_malformed_and_empty_files_name_the_line() {
        let header = METRIC_COLUMNS.join(",");
        let good = "curriculum,0,400,o1,1.000000,2.000000,0.500000,3.000000,1.000000";
        // Cut mid-row: the number is shorter but parses; the missing line end gives it away.
        let cut = format!("{header}\n{good}\n{}", &good[..good.len() - 4]);
        assert!(error_of(&cut).contains("metrics.csv:3:") && error_of(&cut).contains("truncated"));
        let short = format!("{header}\n{good}\ncurriculum,0,400,o1,1.0\n");
        assert!(error_of(&short).contains(":3: malformed row: 5 cells"));
        let nan = format!("{header}\n{good}\ncurriculum,0,4x0,o1,1,2,0.5,3,1\n");
        assert!(error_of(&nan).contains(":3: malformed row: `4x0` is not a valid `step`"));
        let quote = format!("{header}\ncurriculum,0,400,\"o1 | o2,1,2,0.5,3,1\n");
        assert!(error_of(&quote).contains(":2: malformed row: an unclosed quote"));
        assert!(error_of("").contains("is empty"));
        assert!(error_of(&format!("{header}\n")).contains("no rows"));
        assert!(error_of("a,b\n1,2\n").contains(":1: the header is `a,b`"));
        // Scores are finite; only `sampled` may be NaN (nothing sampled).
        let nan_score = format!("{header}\n{good}\ncurriculum,0,400,o1,1,2,NaN,3,1\n");
        assert!(
            error_of(&nan_score).contains(":3: malformed row: `NaN` is not a valid `normalised`")
        );
        let inf = format!("{header}\ncurriculum,0,400,o1,inf,2,0.5,3,1\n");
        assert!(error_of(&inf).contains(":2: malformed row: `inf` is not a valid `sampled`"));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("metrics.csv");
        std::fs::write(&p, format!("{header}\ncurriculum,0,400,o1,NaN,2,0.5,3,1\n")).unwrap();
        assert!(read_metrics(&p).unwrap()[0].rec.sampled.is_nan());
    }
}
