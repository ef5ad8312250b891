//! Evaluated training runs: drives the agent crate's trainers in chunks up to each evaluation
//! point, evaluating with the exact oracle every few thousand steps and saving agent files.

use std::path::{Path, PathBuf};

use agent::baseline::BaselineTrainer;
use agent::checkpoint::Checkpoint;
use agent::config::TrainConfig;
use agent::eval::{EvalRecord, LogicEval};
use agent::train::{LinearTrainer, LogicTrainer, Progress};
use burn::tensor::Device;
use indicatif::ProgressBar;
use morl_env::{NavEnv, Oracle};
use spec_lang::{Spec, Vocab};

use crate::agentfile::{self, AgentMeta};
use crate::pool::Job;
use crate::progress::Bars;
use crate::stats::mean;
use crate::{Failure, seeds};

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
                    seed: seeds::BASELINE_CHUNKS.seed(cfg.seed, i),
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
}
