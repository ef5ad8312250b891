//! The pieces every training experiment shares: a small pool that runs independent jobs (agents,
//! chunks of baselines) on the machine's cores, training loops that evaluate with the exact oracle
//! every few thousand steps, the `metrics.csv` rows, and the score-versus-steps figures.
//!
//! Jobs are independent and seeded, so results do not depend on how many threads run them.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use agent::baseline::BaselineTrainer;
use agent::checkpoint::Checkpoint;
use agent::config::TrainConfig;
use agent::eval::{EvalRecord, LogicEval};
use agent::train::{LinearTrainer, LogicTrainer, Progress};
use burn::tensor::Device;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use morl_env::{NavEnv, Oracle};
use serde::{Deserialize, Serialize};
use spec_lang::{Spec, Vocab};

use crate::Failure;
use crate::agentfile::{self, AgentMeta};
use crate::plot::{self, LinePanel, RefLine, Series};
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
        let cells = split_csv(line);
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

fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Progress bars for a run (hidden when stderr is not a terminal).
pub struct Bars {
    multi: MultiProgress,
}

impl Bars {
    /// A set of bars drawn on stderr.
    pub fn new() -> Bars {
        Bars {
            multi: MultiProgress::with_draw_target(ProgressDrawTarget::stderr()),
        }
    }

    /// A new bar of `len` steps.
    pub fn bar(&self, len: u64, prefix: &str) -> ProgressBar {
        let pb = self.multi.add(ProgressBar::new(len));
        pb.set_style(
            ProgressStyle::with_template(
                "{prefix:>16} [{elapsed_precise}] {wide_bar} {pos}/{len} (ETA {eta}) {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        pb.set_prefix(prefix.to_string());
        pb
    }
}

/// An independent unit of work for [`run_jobs`].
pub type Job<'a, R> = Box<dyn FnOnce() -> Result<R, Failure> + Send + 'a>;

/// Runs independent jobs on `threads` worker threads; results come back in job order.
pub fn run_jobs<'a, R: Send>(threads: usize, jobs: Vec<Job<'a, R>>) -> Result<Vec<R>, Failure> {
    let n = jobs.len();
    let queue: Mutex<Vec<(usize, Job<'a, R>)>> =
        Mutex::new(jobs.into_iter().enumerate().rev().collect());
    let results: Mutex<Vec<Option<Result<R, Failure>>>> =
        Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, n.max(1)) {
            s.spawn(|| {
                loop {
                    let next = queue.lock().map(|mut q| q.pop()).unwrap_or(None);
                    let Some((i, job)) = next else { break };
                    let r = job();
                    let failed = r.is_err();
                    if let Ok(mut res) = results.lock() {
                        res[i] = Some(r);
                    }
                    if failed {
                        // Drain the queue: one failure ends the run.
                        if let Ok(mut q) = queue.lock() {
                            q.clear();
                        }
                    }
                }
            });
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| Failure::other("a worker thread panicked"))?;
    let mut out = Vec::with_capacity(n);
    for r in results {
        match r {
            Some(Ok(v)) => out.push(v),
            Some(Err(e)) => return Err(e),
            None => return Err(Failure::other("a job did not run (an earlier job failed)")),
        }
    }
    Ok(out)
}

/// Worker threads to use: `--threads` or the machine's parallelism.
pub fn threads(requested: Option<usize>) -> usize {
    requested
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
}

/// What an evaluated run needs besides the trainer.
pub struct EvalPlan<'a> {
    /// The environment.
    pub env: &'a NavEnv,
    /// Its oracle.
    pub oracle: &'a Oracle,
    /// Specs to evaluate on.
    pub test: &'a [Spec],
    /// Evaluate every this many steps (and at 0 and at the end).
    pub every: usize,
    /// Sampled episodes per spec per evaluation.
    pub episodes: usize,
    /// Seed of the sampled episodes.
    pub seed: u64,
}

fn eval_logic(
    plan: &EvalPlan<'_>,
    trainer: &LogicTrainer,
    vocab: &Vocab,
    device: &Device,
) -> Result<Vec<EvalRecord>, Failure> {
    let ev = LogicEval::new(trainer.model(), plan.env, vocab, device).map_err(Failure::other)?;
    ev.evaluate(
        plan.test,
        plan.oracle,
        trainer.step(),
        plan.episodes,
        plan.seed,
    )
    .map_err(Failure::other)
}

/// Steps of the next chunk: up to the next evaluation point.
fn next_chunk(step: usize, total: usize, every: usize) -> usize {
    let every = every.max(1);
    let next = ((step / every) + 1) * every;
    next.min(total) - step
}

/// A trainer that [`train_run`] drives: the logic and the linear agent.
pub trait ChunkTrainer {
    /// Environment steps done.
    fn step(&self) -> usize;
    /// Trains for `steps` more environment steps.
    fn train(&mut self, steps: usize, hook: &mut dyn FnMut(&Progress)) -> agent::Result<()>;
    /// A checkpoint without the replay buffer (what an agent file holds).
    fn snapshot(&self) -> agent::Result<Checkpoint>;
}

impl ChunkTrainer for LogicTrainer {
    fn step(&self) -> usize {
        LogicTrainer::step(self)
    }
    fn train(&mut self, steps: usize, hook: &mut dyn FnMut(&Progress)) -> agent::Result<()> {
        self.run(steps, hook)
    }
    fn snapshot(&self) -> agent::Result<Checkpoint> {
        self.checkpoint(false)
    }
}

impl ChunkTrainer for LinearTrainer {
    fn step(&self) -> usize {
        LinearTrainer::step(self)
    }
    fn train(&mut self, steps: usize, hook: &mut dyn FnMut(&Progress)) -> agent::Result<()> {
        self.run(steps, hook)
    }
    fn snapshot(&self) -> agent::Result<Checkpoint> {
        self.checkpoint(false)
    }
}

/// Trains `trainer` up to `steps` environment steps, calling `evaluate` at the start, every
/// `every` steps and at the end; returns everything it returned. The bar shows the mean `score`
/// of the latest evaluation. `save` names an agent file to write at the end (and `save_at` extra
/// steps at which to write `<stem>-<step>.ckpt` too).
#[allow(clippy::too_many_arguments)]
pub fn train_run<T: ChunkTrainer, R>(
    trainer: &mut T,
    every: usize,
    steps: usize,
    pb: &ProgressBar,
    save: Option<(&Path, AgentMeta)>,
    save_at: &[usize],
    evaluate: &mut dyn FnMut(&T) -> Result<Vec<R>, Failure>,
    score: fn(&R) -> f64,
) -> Result<Vec<R>, Failure> {
    let mut records = evaluate(trainer)?;
    let write = |trainer: &T, path: &Path, meta: &AgentMeta| -> Result<(), Failure> {
        let m = AgentMeta {
            step: trainer.step(),
            ..meta.clone()
        };
        agentfile::save(path, &m, &trainer.snapshot().map_err(Failure::other)?)
    };
    while trainer.step() < steps {
        let chunk = next_chunk(trainer.step(), steps, every);
        let chunk = match save_at.iter().find(|&&s| s > trainer.step()) {
            Some(&s) => chunk.min(s - trainer.step()),
            None => chunk,
        };
        trainer
            .train(chunk, &mut |p| {
                if p.step % 250 == 0 {
                    pb.set_position(p.step as u64);
                    if let Some(l) = p.loss {
                        let len = if p.curriculum_len > 0 {
                            format!(" L {}", p.curriculum_len)
                        } else {
                            String::new()
                        };
                        pb.set_message(format!("loss {l:.4} eps {:.2}{len}", p.epsilon));
                    }
                }
            })
            .map_err(Failure::other)?;
        pb.set_position(trainer.step() as u64);
        let step = trainer.step();
        if step.is_multiple_of(every.max(1)) || step == steps {
            let latest = evaluate(trainer)?;
            let mean = mean(latest.iter().map(score));
            pb.set_message(format!("normalised {mean:.3}"));
            records.extend(latest);
        }
        if let Some((path, meta)) = &save
            && save_at.contains(&step)
        {
            write(trainer, &with_step(path, step), meta)?;
        }
    }
    if let Some((path, meta)) = &save {
        write(trainer, path, meta)?;
    }
    pb.finish();
    Ok(records)
}

/// [`train_run`] for a logic agent evaluated on `plan.test`.
#[allow(clippy::too_many_arguments)]
pub fn logic_run(
    trainer: &mut LogicTrainer,
    plan: &EvalPlan<'_>,
    vocab: &Vocab,
    device: &Device,
    steps: usize,
    pb: &ProgressBar,
    save: Option<(&Path, AgentMeta)>,
    save_at: &[usize],
) -> Result<Vec<EvalRecord>, Failure> {
    train_run(
        trainer,
        plan.every,
        steps,
        pb,
        save,
        save_at,
        &mut |t| eval_logic(plan, t, vocab, device),
        |r| r.normalised,
    )
}

/// `dir/name.ckpt` → `dir/name-<step>.ckpt`.
pub fn with_step(path: &Path, step: usize) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or("agent".into(), |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}-{step}.ckpt"))
}

/// Trains single-spec baselines (one batched network) for `steps`, evaluating each on its own
/// spec every `plan.every` steps.
pub fn baseline_run(
    trainer: &mut BaselineTrainer,
    plan: &EvalPlan<'_>,
    steps: usize,
    pb: &ProgressBar,
) -> Result<Vec<EvalRecord>, Failure> {
    let mut records = trainer
        .evaluate(plan.oracle, plan.episodes, plan.seed)
        .map_err(Failure::other)?;
    while trainer.step() < steps {
        let chunk = next_chunk(trainer.step(), steps, plan.every);
        trainer
            .run(chunk, &mut |p| {
                if p.step % 250 == 0 {
                    pb.set_position(p.step as u64);
                }
            })
            .map_err(Failure::other)?;
        pb.set_position(trainer.step() as u64);
        records.extend(
            trainer
                .evaluate(plan.oracle, plan.episodes, plan.seed)
                .map_err(Failure::other)?,
        );
    }
    pb.finish();
    Ok(records)
}

#[allow(clippy::too_many_arguments)]
/// Baselines for `specs`, trained in fixed chunks of `chunk` specs (the chunking, not the thread
/// count, fixes the random streams), each chunk one job.
pub fn baseline_jobs<'a>(
    env: &'a NavEnv,
    plan: &'a EvalPlan<'a>,
    specs: &'a [Spec],
    cfg: &'a TrainConfig,
    chunk: usize,
    steps: usize,
    device: &'a Device,
    bars: &'a Bars,
) -> Vec<Job<'a, Vec<EvalRecord>>> {
    specs
        .chunks(chunk.max(1))
        .enumerate()
        .map(|(i, part)| {
            let job = move || {
                let c = TrainConfig {
                    seed: morl_env::sub_seed(cfg.seed, 10_000 + i),
                    ..cfg.clone()
                };
                let pb = bars.bar(steps as u64, &format!("baselines {}", i + 1));
                let mut t = BaselineTrainer::new(env, part, &c, device).map_err(Failure::other)?;
                baseline_run(&mut t, plan, steps, &pb)
            };
            Box::new(job) as Box<dyn FnOnce() -> _ + Send + 'a>
        })
        .collect()
}

/// Mean of an iterator (NaN when empty).
pub fn mean(it: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = it.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Quantile (linear interpolation) of a sorted slice.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// Which score a figure shows.
#[derive(Clone, Copy, Debug)]
pub enum Measure {
    /// Mean sampled episode score (the paper's measure).
    Sampled,
    /// Exact expected score of the greedy policy.
    Exact,
    /// Normalised exact score.
    Normalised,
}

impl Measure {
    fn get(self, r: &EvalRecord) -> f64 {
        match self {
            Measure::Sampled => r.sampled,
            Measure::Exact => r.exact,
            Measure::Normalised => r.normalised,
        }
    }

    /// Axis label.
    pub fn label(self) -> &'static str {
        match self {
            Measure::Sampled => "mean sampled episode score",
            Measure::Exact => "exact expected score",
            Measure::Normalised => "normalised score (1 = optimal, 0 = random)",
        }
    }
}

/// One curve per agent: at each step the mean over specs (and seeds), with an interquartile band.
///
/// An agent evaluated on fewer specs than another (baselines on the first N test specs) is
/// labelled `agent (k of n specs)`: its raw scores average another set of specs.
pub fn curves(rows: &[Row], measure: Measure) -> Vec<Series> {
    let agents = agents(rows);
    let spec_count = |a: &str| {
        rows.iter()
            .filter(|r| r.agent == a)
            .map(|r| r.rec.spec.as_str())
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    };
    let counts: Vec<usize> = agents.iter().map(|a| spec_count(a)).collect();
    let most = counts.iter().copied().max().unwrap_or(0);
    agents
        .iter()
        .zip(&counts)
        .map(|(a, &k)| {
            let label = if k < most {
                format!("{a} ({k} of {most} specs)")
            } else {
                a.to_string()
            };
            (a, label)
        })
        .map(|(a, label)| {
            let mut steps: Vec<usize> = rows
                .iter()
                .filter(|r| r.agent == *a)
                .map(|r| r.rec.step)
                .collect();
            steps.sort_unstable();
            steps.dedup();
            let points = steps
                .iter()
                .map(|&s| {
                    let mut v: Vec<f64> = rows
                        .iter()
                        .filter(|r| r.agent == *a && r.rec.step == s)
                        .map(|r| measure.get(&r.rec))
                        .filter(|x| x.is_finite())
                        .collect();
                    v.sort_by(f64::total_cmp);
                    let m = mean(v.iter().copied());
                    (s as f64, m, quantile(&v, 0.25), quantile(&v, 0.75))
                })
                .collect();
            Series { label, points }
        })
        .collect()
}

/// Reference levels for a measure: the mean optimum and mean random value of the evaluated specs.
pub fn refs(rows: &[Row], measure: Measure) -> Vec<RefLine> {
    match measure {
        Measure::Normalised => vec![
            RefLine {
                label: "optimum (1)".into(),
                y: 1.0,
            },
            RefLine {
                label: "random (0)".into(),
                y: 0.0,
            },
        ],
        _ => {
            // Each spec once (the oracle's figures do not change over steps).
            let mut seen = std::collections::BTreeMap::new();
            for r in rows {
                seen.entry(r.rec.spec.clone())
                    .or_insert((r.rec.optimum, r.rec.random));
            }
            vec![
                RefLine {
                    label: "optimum (oracle)".into(),
                    y: mean(seen.values().map(|v| v.0)),
                },
                RefLine {
                    label: "random policy".into(),
                    y: mean(seen.values().map(|v| v.1)),
                },
            ]
        }
    }
}

/// Draws the standard figures of a run: `<stem>-sampled`, `<stem>-exact`, `<stem>-normalised`.
pub fn curve_figures(
    dir: &Path,
    stem: &str,
    title: &str,
    rows: &[Row],
) -> Result<Vec<PathBuf>, Failure> {
    let mut files = Vec::new();
    for (suffix, m) in [
        ("sampled", Measure::Sampled),
        ("exact", Measure::Exact),
        ("normalised", Measure::Normalised),
    ] {
        let panel = LinePanel {
            title: "band: interquartile range over specs (and seeds)".into(),
            x_label: "environment steps".into(),
            y_label: m.label().into(),
            series: curves(rows, m),
            refs: refs(rows, m),
        };
        files.extend(plot::line_panels(
            &dir.join(format!("{stem}-{suffix}")),
            title,
            &[panel],
            1,
        )?);
    }
    Ok(files)
}

/// Final-step summary per agent: mean/median normalised, mean exact and sampled scores.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AgentSummary {
    /// The agent.
    pub agent: String,
    /// Its last evaluated step.
    pub step: usize,
    /// Specs × seeds evaluated there.
    pub n: usize,
    /// Mean normalised score.
    pub mean_normalised: f64,
    /// Median normalised score.
    pub median_normalised: f64,
    /// Mean exact score.
    pub mean_exact: f64,
    /// Mean sampled score.
    pub mean_sampled: f64,
    /// Mean optimum of the specs.
    pub mean_optimum: f64,
    /// Mean random-policy value of the specs.
    pub mean_random: f64,
}

/// The final-step summary of every agent in `rows`.
pub fn summarise(rows: &[Row]) -> Vec<AgentSummary> {
    agents(rows)
        .into_iter()
        .map(|a| {
            let (last, at) = final_records(rows, a);
            let mut norm: Vec<f64> = at.iter().map(|r| r.normalised).collect();
            norm.sort_by(f64::total_cmp);
            AgentSummary {
                agent: a.to_string(),
                step: last,
                n: at.len(),
                mean_normalised: mean(norm.iter().copied()),
                median_normalised: quantile(&norm, 0.5),
                mean_exact: mean(at.iter().map(|r| r.exact)),
                mean_sampled: mean(at.iter().map(|r| r.sampled)),
                mean_optimum: mean(at.iter().map(|r| r.optimum)),
                mean_random: mean(at.iter().map(|r| r.random)),
            }
        })
        .collect()
}

/// The agents of some rows, in order of first appearance.
pub fn agents(rows: &[Row]) -> Vec<&str> {
    let mut agents: Vec<&str> = Vec::new();
    for r in rows {
        if !agents.contains(&r.agent.as_str()) {
            agents.push(&r.agent);
        }
    }
    agents
}

/// An agent's last evaluated step and its evaluations there (every spec and seed).
pub fn final_records<'a>(rows: &'a [Row], agent: &str) -> (usize, Vec<&'a EvalRecord>) {
    let last = rows
        .iter()
        .filter(|r| r.agent == agent)
        .map(|r| r.rec.step)
        .max()
        .unwrap_or(0);
    let at = rows
        .iter()
        .filter(|r| r.agent == agent && r.rec.step == last)
        .map(|r| &r.rec)
        .collect();
    (last, at)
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
    fn chunks_stop_at_evaluation_points() {
        assert_eq!(next_chunk(0, 10_000, 3_000), 3_000);
        assert_eq!(next_chunk(3_000, 10_000, 3_000), 3_000);
        assert_eq!(next_chunk(9_000, 10_000, 3_000), 1_000);
        assert_eq!(next_chunk(100, 10_000, 3_000), 2_900);
    }

    #[test]
    fn quantiles_interpolate() {
        let v = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(quantile(&v, 0.5), 1.5);
        assert_eq!(quantile(&v, 0.0), 0.0);
        assert_eq!(quantile(&v, 1.0), 3.0);
        assert!(quantile(&[], 0.5).is_nan());
    }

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

    #[test]
    fn curves_average_per_step_and_name_a_smaller_spec_set() {
        let row = |agent: &str, step: usize, spec: &str, sampled: f64| Row {
            agent: agent.into(),
            seed: 0,
            rec: EvalRecord {
                step,
                spec: spec.into(),
                sampled,
                exact: sampled,
                normalised: sampled / 10.0,
                optimum: 10.0,
                random: 0.0,
            },
        };
        let rows = vec![
            row("logic", 0, "o1", 2.0),
            row("logic", 0, "o2", 4.0),
            row("logic", 5, "o1", 6.0),
            row("logic", 5, "o2", 8.0),
            row("baseline", 5, "o1", 9.0),
        ];
        let c = curves(&rows, Measure::Sampled);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].label, "logic");
        assert_eq!(c[1].label, "baseline (1 of 2 specs)");
        assert_eq!(c[0].points.len(), 2);
        assert_eq!(c[0].points[0].0, 0.0);
        assert_eq!(c[0].points[0].1, 3.0);
        assert_eq!(c[0].points[1].1, 7.0);
        assert_eq!(c[1].points, vec![(5.0, 9.0, 9.0, 9.0)]);
        let n = curves(&rows, Measure::Normalised);
        assert!((n[0].points[1].1 - 0.7).abs() < 1e-12);
    }

    #[test]
    fn jobs_keep_their_order_and_stop_on_failure() {
        let jobs: Vec<Job<'static, usize>> = (0..6usize)
            .map(|i| Box::new(move || Ok(i * 10)) as Box<_>)
            .collect();
        assert_eq!(run_jobs(3, jobs).unwrap(), vec![0, 10, 20, 30, 40, 50]);
        let jobs: Vec<Job<'static, usize>> = vec![
            Box::new(|| Ok(1usize)),
            Box::new(|| Err(Failure::other("boom"))),
        ];
        assert!(run_jobs(1, jobs).is_err());
    }
}
