//! Evaluated training runs: the agent crate's loop on its evaluation schedule, evaluating with the
//! exact oracle at each evaluation point and saving agent files.

use std::path::{Path, PathBuf};

use agent::config::TrainConfig;
use agent::eval::EvalRecord;
use agent::scoring::Scorer;
use agent::train::{BaselineTrainer, Baselines, Conditioning, LogicTrainer, Progress, Trainer};
use burn::tensor::Device;
use indicatif::ProgressBar;
use morl_env::{MoEnv, World};
use spec_lang::{Spec, Vocab};

use crate::agentfile::{self, AgentMeta};
use crate::pool::Job;
use crate::progress::Bars;
use crate::stats::mean;
use crate::{Failure, seeds};

/// What an evaluated run needs besides the trainer.
pub struct EvalPlan<'a> {
    /// The world's exact scorer.
    pub scorer: &'a Scorer<World>,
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
    trainer: &LogicTrainer<World>,
    vocab: &Vocab,
    device: &Device,
) -> Result<Vec<EvalRecord>, Failure> {
    let policies = plan
        .scorer
        .logic_policies(&trainer.model(), vocab, plan.test, device)?;
    Ok(plan.scorer.score(
        plan.test,
        &policies,
        trainer.step(),
        plan.episodes,
        plan.seed,
    )?)
}

/// An evaluation of a trainer at an evaluation point.
pub type Evaluate<'a, E, C, R> = dyn FnMut(&Trainer<E, C>) -> Result<Vec<R>, Failure> + 'a;

/// Shows a trainer's progress on its bar (every 250 steps).
fn show(pb: &ProgressBar, p: &Progress) {
    if p.step.is_multiple_of(250) {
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
}

/// Trains `trainer` up to `steps` environment steps on the agent crate's evaluation schedule
/// (the start, every `eval_every` steps of its configuration, the end), calling `evaluate` at
/// each evaluation point; returns everything it returned. The bar shows the mean `score` of the
/// latest evaluation. `save` names an agent file to write at the end (and `save_at` extra steps
/// at which to write `<stem>-<step>.ckpt` too).
#[allow(clippy::too_many_arguments)]
pub fn train_run<E: MoEnv + Clone, C: Conditioning, R>(
    trainer: &mut Trainer<E, C>,
    steps: usize,
    pb: &ProgressBar,
    save: Option<(&Path, AgentMeta)>,
    save_at: &[usize],
    evaluate: &mut Evaluate<'_, E, C, R>,
    score: fn(&R) -> f64,
) -> Result<Vec<R>, Failure> {
    let mut records = Vec::new();
    let write = |trainer: &Trainer<E, C>, path: &Path, meta: &AgentMeta| -> Result<(), Failure> {
        let m = AgentMeta {
            step: trainer.step(),
            ..meta.clone()
        };
        agentfile::save(path, &m, &trainer.checkpoint(false)?)
    };
    trainer.run_schedule(steps, save_at, &mut |p| show(pb, p), &mut |t, stop| {
        pb.set_position(stop.step as u64);
        if stop.evaluate {
            let latest = evaluate(t)?;
            if stop.step > 0 {
                let mean = mean(latest.iter().map(score));
                pb.set_message(format!("normalised {mean:.3}"));
            }
            records.extend(latest);
        }
        if let Some((path, meta)) = &save
            && save_at.contains(&stop.step)
        {
            write(t, &with_step(path, stop.step), meta)?;
        }
        Ok::<(), Failure>(())
    })?;
    if let Some((path, meta)) = &save {
        write(trainer, path, meta)?;
    }
    pb.finish();
    Ok(records)
}

/// [`train_run`] for a logic agent evaluated on `plan.test`.
#[allow(clippy::too_many_arguments)]
pub fn logic_run(
    trainer: &mut LogicTrainer<World>,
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
        steps,
        pb,
        save,
        save_at,
        &mut |t| eval_logic(plan, t, vocab, device),
        |r| r.normalised,
    )
}

/// A trainer configuration that evaluates every `every` steps.
pub fn evaluated(cfg: &TrainConfig, every: usize) -> TrainConfig {
    TrainConfig {
        eval_every: every,
        ..cfg.clone()
    }
}

/// `dir/name.ckpt` → `dir/name-<step>.ckpt`.
pub fn with_step(path: &Path, step: usize) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or("agent".into(), |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}-{step}.ckpt"))
}

/// Trains single-spec baselines (one batched network) for `steps`, evaluating each on its own
/// spec at every evaluation point.
pub fn baseline_run(
    trainer: &mut BaselineTrainer<World>,
    plan: &EvalPlan<'_>,
    steps: usize,
    pb: &ProgressBar,
    device: &Device,
) -> Result<Vec<EvalRecord>, Failure> {
    train_run(
        trainer,
        steps,
        pb,
        None,
        &[],
        &mut |t| {
            let policies = plan.scorer.batched_policies(&t.model(), device)?;
            let specs = t.conditioning().specs();
            Ok(plan
                .scorer
                .score(specs, &policies, t.step(), plan.episodes, plan.seed)?)
        },
        |r| r.normalised,
    )
}

#[allow(clippy::too_many_arguments)]
/// Baselines for `specs`, trained in fixed chunks of `chunk` specs (the chunking, not the thread
/// count, fixes the random streams), each chunk one job.
pub fn baseline_jobs<'a>(
    env: &'a World,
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
                    eval_every: plan.every,
                    ..cfg.clone()
                };
                let pb = bars.bar(steps as u64, &format!("baselines {}", i + 1));
                let mut t = Trainer::new(env, Baselines::new(part)?, &c, device)?;
                baseline_run(&mut t, plan, steps, &pb, device)
            };
            Box::new(job) as Box<dyn FnOnce() -> _ + Send + 'a>
        })
        .collect()
}
