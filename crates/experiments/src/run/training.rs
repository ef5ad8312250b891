//! Evaluated training runs: the agent crate's loop on its evaluation schedule, evaluating with the
//! exact oracle at each evaluation point and saving agent files.

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use agent::learn::config::TrainConfig;
use agent::learn::train::{
    BaselineTrainer, Baselines, Conditioning, LogicTrainer, Progress, SfGpiTrainer, Trainer,
};
use agent::score::record::EvalRecord;
use agent::score::scoring::Scorer;
use burn::tensor::Device;
use indicatif::ProgressBar;
use morl_env::{MoEnv, World};
use spec_lang::{Spec, Vocab};

use crate::Failure;
use crate::inputs::agentfile::{self, AgentMeta};
use crate::results::stats::{mean, quantile};
use crate::run::jobs::Durable;
use crate::run::pool::Job;
use crate::run::progress::Bars;
use crate::run::progress::JobOutputs;
use crate::run::seeds;
use crate::run::tensorboard::EventWriter;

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

/// Something an evaluation returns that has an exact and a normalised score.
pub trait Scored {
    /// The exact normalised score.
    fn normalised(&self) -> f64;
    /// The exact expected spec return.
    fn exact(&self) -> f64;
}

impl Scored for EvalRecord {
    fn normalised(&self) -> f64 {
        self.normalised
    }
    fn exact(&self) -> f64 {
        self.exact
    }
}

impl Scored for crate::results::metrics::Row {
    fn normalised(&self) -> f64 {
        self.rec.normalised
    }
    fn exact(&self) -> f64 {
        self.rec.exact
    }
}

/// The TensorBoard view of one training run: CleanRL's scalar names where they apply, every
/// 250 steps, plus the evaluations.
struct Live {
    events: Option<EventWriter>,
    start: std::time::Instant,
    episodes: usize,
}

impl Live {
    fn step(&mut self, p: &Progress) -> Result<(), Failure> {
        let Some(w) = &mut self.events else {
            return Ok(());
        };
        if p.episodes != self.episodes {
            self.episodes = p.episodes;
            if let Some(r) = p.episode_score {
                w.scalar("charts/episodic_return", p.step, r)?;
            }
        }
        if p.step.is_multiple_of(250) {
            if let Some(l) = p.loss {
                w.scalar("losses/td_loss", p.step, f64::from(l))?;
            }
            if let Some(q) = p.q_values {
                w.scalar("losses/q_values", p.step, f64::from(q))?;
            }
            w.scalar("charts/epsilon", p.step, p.epsilon)?;
            w.scalar("charts/learning_rate", p.step, p.learning_rate)?;
            let secs = self.start.elapsed().as_secs_f64();
            if secs > 0.0 {
                w.scalar("charts/SPS", p.step, p.step as f64 / secs)?;
            }
            if p.curriculum_len > 0 {
                w.scalar("curriculum/max_len", p.step, p.curriculum_len as f64)?;
            }
        }
        Ok(())
    }

    fn evaluation<R: Scored>(&mut self, step: usize, latest: &[R]) -> Result<(), Failure> {
        let Some(w) = &mut self.events else {
            return Ok(());
        };
        let mut norm: Vec<f64> = latest.iter().map(Scored::normalised).collect();
        norm.sort_by(f64::total_cmp);
        w.scalar("eval/normalised_mean", step, mean(norm.iter().copied()))?;
        w.scalar("eval/normalised_median", step, quantile(&norm, 0.5))?;
        w.scalar(
            "eval/exact_mean",
            step,
            mean(latest.iter().map(Scored::exact)),
        )?;
        w.flush()
    }
}

/// Trains `trainer` up to `steps` environment steps on the agent crate's evaluation schedule
/// (the start, every `eval_every` steps of its configuration, the end), calling `evaluate` at
/// each evaluation point; returns everything it returned. The bar shows the mean normalised score
/// of the latest evaluation. `out` says where the TensorBoard view of the run goes and where the
/// job keeps its resumable state: a finished job returns its saved rows without training, an
/// unfinished one continues from its last saved state (every `checkpoint_every` steps) to the
/// same result as an uninterrupted run. `save` names an agent file to write at the end (and
/// `save_at` extra steps at which to write `<stem>-<step>.ckpt` too).
#[allow(clippy::too_many_arguments)]
pub fn train_run<E: MoEnv + Clone, C: Conditioning, R: Scored + Durable>(
    trainer: &mut Trainer<E, C>,
    steps: usize,
    pb: &ProgressBar,
    out: JobOutputs,
    save: Option<(&Path, AgentMeta)>,
    save_at: &[usize],
    evaluate: &mut Evaluate<'_, E, C, R>,
) -> Result<Vec<R>, Failure> {
    let job = out.job.as_ref();
    let mut records = Vec::new();
    let mut resumed_at = None;
    if let Some(job) = job {
        if let Some(rows) = job.done::<R>()? {
            pb.finish_with_message("done (resumed)");
            return Ok(rows);
        }
        if let Some(saved) = job.saved::<R>()? {
            trainer.restore(&saved.checkpoint)?;
            records = saved.rows;
            resumed_at = Some(trainer.step());
        }
    }
    let mut stops = save_at.to_vec();
    if let Some(job) = job {
        stops.extend(job.stops(trainer.step(), steps));
    }
    let events = out.event_writer()?;
    let write = |trainer: &Trainer<E, C>, path: &Path, meta: &AgentMeta| -> Result<(), Failure> {
        let m = AgentMeta {
            step: trainer.step(),
            ..meta.clone()
        };
        agentfile::save(path, &m, &trainer.checkpoint(false)?)
    };
    let live = RefCell::new(Live {
        events,
        start: std::time::Instant::now(),
        episodes: 0,
    });
    // The step hook cannot fail; the first event-file error is kept and returned at the next stop.
    let mut log_error: Option<Failure> = None;
    let log_error = RefCell::new(&mut log_error);
    trainer.run_schedule(
        steps,
        &stops,
        &mut |p| {
            show(pb, p);
            if let Err(e) = live.borrow_mut().step(p) {
                log_error.borrow_mut().get_or_insert(e);
            }
        },
        &mut |t, stop| {
            if let Some(e) = log_error.borrow_mut().take() {
                return Err(e);
            }
            pb.set_position(stop.step as u64);
            // A resumed run starts at its saved stop, whose work is in the saved state already.
            if resumed_at == Some(stop.step) {
                return Ok(());
            }
            if stop.evaluate {
                let latest = evaluate(t)?;
                if stop.step > 0 {
                    let mean = mean(latest.iter().map(Scored::normalised));
                    pb.set_message(format!("normalised {mean:.3}"));
                }
                live.borrow_mut().evaluation(stop.step, &latest)?;
                records.extend(latest);
            }
            if let Some((path, meta)) = &save
                && save_at.contains(&stop.step)
            {
                write(t, &with_step(path, stop.step), meta)?;
            }
            if let Some(job) = job
                && job.due(stop.step)
                && stop.step < steps
            {
                job.save(&t.checkpoint(true)?, &records)?;
            }
            Ok::<(), Failure>(())
        },
    )?;
    if let Some((path, meta)) = &save {
        write(trainer, path, meta)?;
    }
    if let Some(job) = job {
        job.finish(&records)?;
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
    out: JobOutputs,
    save: Option<(&Path, AgentMeta)>,
    save_at: &[usize],
) -> Result<Vec<EvalRecord>, Failure> {
    train_run(trainer, steps, pb, out, save, save_at, &mut |t| {
        eval_logic(plan, t, vocab, device)
    })
}

/// [`train_run`] for a successor-feature GPI agent evaluated on `plan.test` (GPI over each
/// test spec's fingerprint).
pub fn sf_run(
    trainer: &mut SfGpiTrainer<World>,
    plan: &EvalPlan<'_>,
    steps: usize,
    pb: &ProgressBar,
    out: JobOutputs,
    save: Option<(&Path, AgentMeta)>,
) -> Result<Vec<EvalRecord>, Failure> {
    train_run(trainer, steps, pb, out, save, &[], &mut |t| {
        let policies = plan.scorer.sf_policies(t.learner().sf(), plan.test)?;
        Ok(plan
            .scorer
            .score(plan.test, &policies, t.step(), plan.episodes, plan.seed)?)
    })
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
    out: JobOutputs,
    device: &Device,
) -> Result<Vec<EvalRecord>, Failure> {
    train_run(trainer, steps, pb, out, None, &[], &mut |t| {
        let policies = plan.scorer.batched_policies(&t.model(), device)?;
        let specs = t.conditioning().specs();
        Ok(plan
            .scorer
            .score(specs, &policies, t.step(), plan.episodes, plan.seed)?)
    })
}

/// The job name of baseline chunk `i` (from 0) under the seed `seed`.
pub fn baseline_label(i: usize, seed: u64) -> String {
    format!("baselines {} s{seed}", i + 1)
}

/// The job names of [`baseline_jobs`] over `n_specs` specs in chunks of `chunk`, in job order.
pub fn baseline_labels(n_specs: usize, chunk: usize, seed: u64) -> Vec<String> {
    (0..n_specs.div_ceil(chunk.max(1)))
        .map(|i| baseline_label(i, seed))
        .collect()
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
                let out = bars.outputs(&baseline_label(i, cfg.seed), c.checkpoint_every);
                let mut t = Trainer::new(env, Baselines::new(part)?, &c, device)?;
                baseline_run(&mut t, plan, steps, &pb, out, device)
            };
            Box::new(job) as Box<dyn FnOnce() -> _ + Send + 'a>
        })
        .collect()
}
