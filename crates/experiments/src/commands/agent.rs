//! Commands that look inside one trained logic agent: `policies` (greedy policies beside the
//! oracle's), `encodings` (value maps along an interpolation, t-SNE of equivalent specs, value maps
//! of equivalent specs) and `query` (any spec typed on the command line).

use std::path::{Path, PathBuf};
use std::time::Instant;

use agent::learn::train::{Logic, Trainer};
use agent::score::eval::{EvalRecord, LogicEval};
use burn::tensor::Device;
use clap::Args;
use morl_env::{MoEnv, NavEnv, Oracle};
use serde::{Deserialize, Serialize};
use serde_json::json;
use spec_lang::Spec;

use crate::figures::plot::{self, GridPanel, PointGroup};
use crate::figures::{heatmaps, paths, tsne};
use crate::inputs::agentfile::{self, AgentMeta, LoadedAgent};
use crate::inputs::{diag, specs};
use crate::results::metrics::{self, rows_of};
use crate::results::stats;
use crate::run::config::ZeroShotConfig;
use crate::run::folder::{self, RunDir};
use crate::run::progress::Bars;
use crate::run::settings::{self, CommonArgs, ExperimentConfig, check_episodes};
use crate::run::training::{self, EvalPlan};
use crate::run::world::World;
use crate::{CmdResult, Failure, backend};

/// The paper's three zero-shot policy specs (its policy figure).
pub const PAPER_POLICY_SPECS: [&str; 3] =
    ["o2 >= 1 & o3", "o3 >= .9 | o3 <= 0", "o1 >= .8 & o3 <= .6"];

/// The eight buckets of the t-SNE figure: each bucket is one spec and its equivalent rewrites.
pub const TSNE_BUCKETS: [&str; 8] = [
    "o1 & o2 & o3",
    "!o3",
    "o3",
    "o1 | o2",
    "o2 >= .5 & o3",
    "!o1 & o2",
    "o1 >= .8 | o3 <= .2",
    "o2 & (o1 | o3)",
];

/// Equivalent specs whose value maps the paper compares (A–D).
pub const EQUIVALENT_TEXTS: [&str; 4] = ["-o3", "(-o3)", "((-o3))", "((-o3 | -o3))"];

/// A text of the paper's specs over o1–o3 for a world of `k` objectives: for `k < 3` each `oN`
/// becomes `o(max(1, N − (3 − k)))` (on 2 objectives `o2 >= 1 & o3` is `o1 >= 1 & o2`), so
/// the paper's figures have a counterpart on every world; for `k >= 3` the text as it is.
pub fn for_objectives(text: &str, k: usize) -> String {
    if k >= 3 {
        return text.to_string();
    }
    let shift = 3 - k;
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let digit = b.get(i + 1).filter(|d| (b'1'..=b'3').contains(d));
        let alone = !b.get(i + 2).is_some_and(u8::is_ascii_digit);
        match digit {
            Some(&d) if b[i] == b'o' && alone => {
                let n = usize::from(d - b'0');
                out.push_str(&format!("o{}", n.saturating_sub(shift).max(1)));
                i += 2;
            }
            _ => {
                out.push(char::from(b[i]));
                i += 1;
            }
        }
    }
    out
}

/// Settings of the commands that need a trained agent.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AgentStudyConfig {
    /// The agent to study; without one, a curriculum agent is trained first (`train_run`).
    pub agent: Option<PathBuf>,
    /// How to train the agent when none is given.
    pub train_run: ZeroShotConfig,
    /// Specs (policies figure).
    pub specs: Vec<String>,
    /// Variants per t-SNE bucket (the paper: 200).
    pub tsne_per_bucket: usize,
    /// t-SNE iterations.
    pub tsne_epochs: usize,
    /// Interpolation points between `-o3` and `o3`.
    pub interpolation_steps: usize,
    /// Sampled episodes per spec.
    pub episodes: usize,
    /// Seed (t-SNE, rewrites, sampled episodes).
    pub seed: u64,
}

impl Default for AgentStudyConfig {
    fn default() -> Self {
        AgentStudyConfig {
            agent: None,
            train_run: ZeroShotConfig {
                no_curriculum: false,
                baselines: 0,
                ..ZeroShotConfig::default()
            },
            specs: PAPER_POLICY_SPECS.iter().map(|s| s.to_string()).collect(),
            tsne_per_bucket: 200,
            tsne_epochs: 1000,
            interpolation_steps: 7,
            episodes: 100,
            seed: 0,
        }
    }
}

impl ExperimentConfig for AgentStudyConfig {
    const NAME: &'static str = "agent study";

    fn quick() -> Self {
        AgentStudyConfig {
            train_run: ZeroShotConfig::quick_pretrain(12),
            tsne_per_bucket: 12,
            tsne_epochs: 100,
            interpolation_steps: 3,
            episodes: 2,
            ..Default::default()
        }
    }

    fn apply(&mut self, seed: Option<u64>, steps: Option<usize>) {
        if let Some(s) = seed {
            self.seed = s;
            self.train_run.seed = s;
        }
        if let Some(s) = steps {
            self.train_run.steps = s;
        }
    }

    fn reads_record_of(experiment: &str) -> bool {
        matches!(experiment, "policies" | "encodings")
    }

    fn validate(&self) -> Result<(), String> {
        if self.tsne_per_bucket == 0 || self.interpolation_steps < 2 {
            return Err("tsne_per_bucket must be >= 1 and interpolation_steps >= 2".into());
        }
        settings::bounded("tsne_per_bucket", self.tsne_per_bucket)?;
        settings::bounded("tsne_epochs", self.tsne_epochs)?;
        settings::bounded("interpolation_steps", self.interpolation_steps)?;
        check_episodes("episodes", self.episodes)?;
        self.train_run
            .train
            .validate()
            .map_err(|e| format!("train_run.train: {e}"))
    }
}

/// Flags of `policies` and `encodings`.
#[derive(Args, Debug)]
pub struct StudyArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// A trained agent (an agent file, or a shipped agent's name: `experiments agents list`);
    /// without it, one is trained.
    #[arg(long)]
    pub agent: Option<PathBuf>,
    /// Specs to draw (repeatable): `policies` draws their policies (default: the paper's three),
    /// `encodings` their value maps (default: four equivalent rewrites of `-o3`).
    #[arg(long = "spec", allow_hyphen_values = true)]
    pub specs: Vec<String>,
}

/// Trains the agent of a study when none was given (and saves it in the run folder).
fn train_agent(
    c: &AgentStudyConfig,
    dir: &RunDir,
    device: &Device,
) -> Result<LoadedAgent, Failure> {
    let run = &c.train_run;
    let world = World::load(run)?;
    let bars = Bars::new().in_folder(dir.root(), c);
    let mut t = run.train.clone();
    t.seed = run.seed;
    t.total_steps = run.steps;
    t.curriculum.enabled = run.curriculum;
    let path = dir.path(folder::CHECKPOINTS).join("agent.ckpt");
    world.nav()?;
    let meta = AgentMeta::logic("curriculum", &world.env, &world.vocab);
    let plan = EvalPlan {
        scorer: &world.scorer,
        test: &world.test,
        every: run.eval_every,
        episodes: 0,
        seed: run.seed,
    };
    let pb = bars.bar(run.steps as u64, "training agent");
    let t = training::evaluated(&t, run.eval_every);
    let mut trainer = Trainer::new(
        &world.env,
        Logic::new(&world.train, &world.vocab)?,
        &t,
        device,
    )?;
    let recs = training::logic_run(
        &mut trainer,
        &plan,
        &world.vocab,
        device,
        run.steps,
        &pb,
        bars.outputs("training agent", t.checkpoint_every),
        Some((&path, meta)),
        &[],
    )?;
    metrics::write_metrics(
        &dir.path(folder::TRAINING_METRICS),
        &rows_of("curriculum", run.seed, recs),
    )?;
    agentfile::load(&path, device)
}

/// What a study works with: its configuration, run folder, device, agent (with its navigation
/// world) and specs.
struct Study {
    c: AgentStudyConfig,
    dir: RunDir,
    device: Device,
    ag: LoadedAgent,
    /// The agent's navigation world (`None`: a port, which `policies` draws as paths).
    nav: Option<NavEnv>,
    specs: Vec<Spec>,
    /// Whether the specs were given (`--spec` or the configuration), not the paper's defaults.
    specs_given: bool,
}

/// A study's configuration, agent, specs and run folder. Every input (flags, configuration,
/// agent file, specs, world) is checked before the run folder is touched; the agent is trained
/// afterwards when none is given.
fn study_setup(a: &StudyArgs, name: &str, ports: bool) -> Result<Study, Failure> {
    let mut c: AgentStudyConfig = settings::resolve_with(&a.common, |c: &mut AgentStudyConfig| {
        if a.agent.is_some() {
            c.agent = a.agent.clone();
        }
        if !a.specs.is_empty() {
            c.specs = a.specs.clone();
        }
    })?;
    let specs_given = c.specs != AgentStudyConfig::default().specs;
    settings::check_out(&a.common, name)?;
    let (device, _) = backend::device().map_err(Failure::other)?;
    let given = c
        .agent
        .as_ref()
        .map(|p| {
            let ag = agentfile::load(p, &device)?;
            if !ports && ag.env.as_nav().is_none() {
                return Err(Failure::input(format!(
                    "error: {}: an agent trained in `{}`; {name} draws the navigation grid, so it \
                     takes navigation-grid agents only (`query` and `policies` draw this one's \
                     paths)",
                    p.display(),
                    ag.env.name()
                )));
            }
            Ok(ag)
        })
        .transpose()?;
    // The objectives and vocabulary the specs are checked against: the given agent's, or those
    // the agent to be trained will have.
    let (objectives, vocab) = match &given {
        Some(ag) => (ag.meta.objectives, ag.meta.vocab.clone()),
        None => {
            let run = &c.train_run;
            run.check_inputs()?;
            let world = crate::inputs::envs::world(
                run.env.as_deref(),
                run.objectives,
                run.map.is_some(),
                run.train.obs,
                || {
                    crate::inputs::envs::EnvArgs {
                        env: None,
                        size: run.size,
                        objectives: run.objectives,
                        map: run.map.clone(),
                    }
                    .load_with_obs(run.train.obs)
                },
            )?;
            if world.as_nav().is_none() {
                return Err(crate::inputs::envs::not_nav(&morl_env::MoEnv::name(&world)));
            }
            let k = morl_env::MoEnv::n_objectives(&world);
            (k, spec_lang::Vocab::new(k))
        }
    };
    if !specs_given && objectives < 3 {
        // The paper's specs name o3: draw their counterparts on this world's objectives.
        c.specs = c
            .specs
            .iter()
            .map(|s| for_objectives(s, objectives))
            .collect();
        eprintln!(
            "note: the paper's specs name o3 and this world has {objectives} objectives: {name} \
             uses {} (give your own with --spec)",
            c.specs.join(", ")
        );
    }
    let specs: Vec<Spec> = c
        .specs
        .iter()
        .map(|s| spec_for(s, objectives, &vocab))
        .collect::<Result<_, _>>()?;
    let (dir, device, _) = settings::start_run(&a.common, name, &c)?;
    let ag = match given {
        Some(ag) => ag,
        None => train_agent(&c, &dir, &device)?,
    };
    let nav = ag.env.as_nav().cloned();
    Ok(Study {
        c,
        dir,
        device,
        ag,
        nav,
        specs,
        specs_given,
    })
}

/// Parses a user's spec for `objectives` and `vocab`: syntax and objectives, then the
/// vocabulary, each error with a caret under the offending text.
fn spec_for(src: &str, objectives: usize, vocab: &spec_lang::Vocab) -> Result<Spec, Failure> {
    let spec = specs::parse_spec(src, Some(objectives))?;
    vocab
        .encode(src)
        .map_err(|e| Failure::Input(diag::render(src, &e)))?;
    Ok(spec)
}

/// Parses a user's spec for an agent: syntax and objectives, then the vocabulary, each error with
/// a caret under the offending text.
pub fn spec_for_agent(src: &str, agent: &LoadedAgent) -> Result<Spec, Failure> {
    spec_for(src, agent.meta.objectives, &agent.meta.vocab)
}

/// Runs `policies`.
pub fn run_policies(a: StudyArgs) -> CmdResult {
    let start = Instant::now();
    let Study {
        c,
        dir,
        device,
        ag,
        nav,
        specs,
        ..
    } = study_setup(&a, "policies", true)?;
    let mut panels = Vec::new();
    let mut out_json = Vec::new();
    let (records, title) = match &nav {
        Some(nav) => {
            let oracle = Oracle::new(nav);
            let ev = LogicEval::new(ag.model.clone(), nav, &ag.meta.vocab, &device)?;
            let records = ev.evaluate(&specs, &oracle, ag.meta.step, c.episodes, c.seed)?;
            let policies = ev.policies(&specs)?;
            for ((spec, policy), rec) in specs.iter().zip(&policies).zip(&records) {
                let rewards = oracle.spec_rewards(spec);
                let opt = oracle.optimum(&rewards);
                panels.push(heatmaps::panel(
                    format!("{spec}: agent (normalised {:.2})", rec.normalised),
                    nav.map(),
                    &rewards,
                    Some(policy.clone()),
                ));
                panels.push(heatmaps::panel(
                    format!("{spec}: oracle's optimal policy"),
                    nav.map(),
                    &rewards,
                    Some(opt.policy.clone()),
                ));
                out_json.push(json!({
                    "spec": spec.to_string(),
                    "scores": rec,
                    "policy": policy,
                    "optimal_policy": opt.policy,
                    "policy_arrows": nav.map().render_policy(policy).map_err(Failure::other)?.lines().collect::<Vec<_>>(),
                }));
            }
            (
                records,
                "Agent policy (left), optimal policy (right)".to_string(),
            )
        }
        // A port: the agent's most likely path for each spec on the port's map, scored exactly.
        None => {
            let (records, policies) =
                agentfile::exact_scores(&ag, &specs, c.episodes, c.seed, &device)?;
            for ((spec, policy), rec) in specs.iter().zip(&policies).zip(&records) {
                let path = morl_env::likely_path(&ag.env, |s| policy.action(s));
                let title = format!("{spec}: normalised {:.2}", rec.normalised);
                panels.extend(paths::port_path(&ag.env, title, &path));
                out_json.push(json!({
                    "spec": spec.to_string(),
                    "scores": rec,
                    "likely_path": path_json(&ag.env, &path),
                }));
            }
            let world = ag.env.name();
            (
                records,
                format!("{world}: the agent's most likely path per spec"),
            )
        }
    };
    let cols = if nav.is_some() {
        2
    } else {
        panels.len().min(3)
    };
    let files = plot::grid_panels(&dir.path(folder::figure::POLICIES), &title, &panels, cols)?;
    let rows = rows_of(&ag.meta.label, ag.config.seed, records.clone());
    metrics::write_metrics(&dir.path(folder::METRICS), &rows)?;
    dir.write_json(folder::POLICIES_JSON, &out_json)?;
    dir.write_json(
        folder::SUMMARY,
        &json!({
            "experiment": "policies",
            "wall_seconds": start.elapsed().as_secs_f64(),
            "agent_step": ag.meta.step,
            "agents": stats::summarise(&rows),
        }),
    )?;
    for r in &records {
        println!(
            "{:<28} exact {:>7.2}  optimum {:>7.2}  random {:>7.2}  normalised {:>6.3}",
            r.spec, r.exact, r.optimum, r.random, r.normalised
        );
    }
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// A most likely path as JSON: each step's observation (as MO-Gymnasium's), action, reward
/// vector and whether it ended the episode.
fn path_json(world: &morl_env::World, path: &[morl_env::PathStep]) -> serde_json::Value {
    json!(
        path.iter()
            .map(|p| json!({
                "observation": world.describe_state(p.state),
                "action": p.action,
                "reward": p.reward,
                "terminated": p.terminated,
            }))
            .collect::<Vec<_>>()
    )
}

/// Runs `encodings`.
pub fn run_encodings(a: StudyArgs) -> CmdResult {
    let start = Instant::now();
    let Study {
        c,
        dir,
        device,
        ag,
        nav,
        specs_given,
        ..
    } = study_setup(&a, "encodings", false)?;
    let nav = nav.ok_or_else(|| Failure::other("encodings takes navigation-grid agents only"))?;
    let k_obj = ag.meta.objectives;
    let on_world = |t: &str| for_objectives(t, k_obj);
    let ev = LogicEval::new(ag.model.clone(), &nav, &ag.meta.vocab, &device)?;
    let mut files = Vec::new();

    // 1. Interpolation between the encodings of -o3 and o3 (o2 and o1 on smaller worlds).
    let (neg, pos) = (on_world("-o3"), on_world("o3"));
    let ends = ev.encodings(&[neg.clone(), pos.clone()])?;
    let k = c.interpolation_steps;
    let mut panels = Vec::new();
    for i in 0..k {
        let t = i as f32 / (k - 1) as f32;
        let enc: Vec<f32> = ends[0]
            .iter()
            .zip(&ends[1])
            .map(|(x, y)| (1.0 - t) * x + t * y)
            .collect();
        panels.push(heatmaps::panel(
            format!("{:.2}·enc({neg}) + {:.2}·enc({pos})", 1.0 - t, t),
            nav.map(),
            &ev.values_from_encoding(&enc),
            None,
        ));
    }
    files.extend(plot::grid_panels(
        &dir.path(folder::figure::INTERPOLATION),
        &format!("Predicted state values along the encodings from {neg} to {pos}"),
        &panels,
        k.min(7),
    )?);

    // 2. t-SNE of equivalent specs in 8 buckets.
    let mut texts = Vec::new();
    let mut groups: Vec<(String, std::ops::Range<usize>)> = Vec::new();
    let mut bases: Vec<String> = TSNE_BUCKETS.iter().map(|t| on_world(t)).collect();
    // Renumbered onto fewer objectives, two buckets may coincide: each is drawn once.
    let mut seen = std::collections::BTreeSet::new();
    bases.retain(|b| seen.insert(b.clone()));
    for (b, base) in bases.iter().enumerate() {
        let spec = specs::parse_spec(base, Some(ag.meta.objectives))?;
        let from = texts.len();
        texts.push(base.to_string());
        texts.extend(spec_lang::equivalent_variants(
            &spec,
            c.tsne_per_bucket.saturating_sub(1),
            c.seed + b as u64,
        ));
        groups.push((base.to_string(), from..texts.len()));
    }
    let encs = ev.encodings(&texts)?;
    let xy = tsne::embed(&encs, c.seed, c.tsne_epochs);
    let point_groups: Vec<PointGroup> = groups
        .iter()
        .map(|(label, r)| PointGroup {
            label: format!("{label} ({})", r.len()),
            points: xy[r.clone()].to_vec(),
        })
        .collect();
    files.extend(plot::scatter(
        &dir.path(folder::figure::TSNE),
        &format!(
            "t-SNE of {} spec encodings: {} buckets of equivalent specs",
            texts.len(),
            groups.len()
        ),
        &point_groups,
    )?);
    let mut csv = crate::files::Csv::new(&["bucket", "text", "x", "y"]);
    for (label, r) in &groups {
        for i in r.clone() {
            csv.push(vec![
                label.clone(),
                texts[i].clone(),
                crate::files::f(xy[i].0),
                crate::files::f(xy[i].1),
            ]);
        }
    }
    csv.write(&dir.path(folder::TSNE_CSV))?;
    let cohesion = bucket_cohesion(&encs, &groups);

    // 3. Value maps of four equivalent specs, or of the specs given with --spec.
    let eq: Vec<String> = if specs_given {
        c.specs.clone()
    } else {
        EQUIVALENT_TEXTS.iter().map(|s| on_world(s)).collect()
    };
    let eq_enc = ev.encodings(&eq)?;
    let maps: Vec<Vec<f32>> = eq_enc.iter().map(|e| ev.values_from_encoding(e)).collect();
    let panels: Vec<GridPanel> = eq
        .iter()
        .zip(&maps)
        .enumerate()
        .map(|(i, (t, v))| {
            heatmaps::panel(
                format!("{}) {t}", (b'A' + i as u8) as char),
                nav.map(),
                v,
                None,
            )
        })
        .collect();
    files.extend(plot::grid_panels(
        &dir.path(folder::figure::EQUIVALENT),
        if specs_given {
            "Predicted state values of the given specs"
        } else {
            "Predicted state values of four equivalent specs"
        },
        &panels,
        eq.len().min(4),
    )?);
    let max_diff: f64 = maps
        .iter()
        .skip(1)
        .flat_map(|m| {
            m.iter()
                .zip(&maps[0])
                .map(|(a, b)| f64::from((a - b).abs()))
        })
        .fold(0.0, f64::max);
    dir.write_json(
        folder::SUMMARY,
        &json!({
            "experiment": "encodings",
            "wall_seconds": start.elapsed().as_secs_f64(),
            "agent_step": ag.meta.step,
            "tsne_points": texts.len(),
            "bucket_cohesion": cohesion,
            "value_map_specs": eq,
            "equivalent_value_max_abs_diff": max_diff,
        }),
    )?;
    println!(
        "t-SNE: {} encodings; mean within-bucket / between-bucket distance {:.3}",
        texts.len(),
        cohesion
    );
    let which = if specs_given {
        "given specs"
    } else {
        "equivalent specs"
    };
    println!("{which}: max |value difference| from the first over cells {max_diff:.4}");
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// Mean within-bucket distance over mean between-bucket distance of the raw encodings (below 1:
/// equivalent specs sit closer together than others).
fn bucket_cohesion(encs: &[Vec<f32>], groups: &[(String, std::ops::Range<usize>)]) -> f64 {
    let dist = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| f64::from((x - y).powi(2)))
            .sum::<f64>()
            .sqrt()
    };
    let bucket_of = |i: usize| groups.iter().position(|(_, r)| r.contains(&i));
    let (mut within, mut nw, mut between, mut nb) = (0.0, 0usize, 0.0, 0usize);
    // A strided subsample keeps this quadratic measure cheap for 1,600 points.
    let idx: Vec<usize> = (0..encs.len()).step_by((encs.len() / 400).max(1)).collect();
    for (x, &i) in idx.iter().enumerate() {
        for &j in &idx[x + 1..] {
            let d = dist(&encs[i], &encs[j]);
            if bucket_of(i) == bucket_of(j) {
                within += d;
                nw += 1;
            } else {
                between += d;
                nb += 1;
            }
        }
    }
    if nw == 0 || nb == 0 || between == 0.0 {
        return f64::NAN;
    }
    (within / nw as f64) / (between / nb as f64)
}

/// `query`: give a trained agent any spec.
#[derive(Args, Debug)]
pub struct QueryArgs {
    /// The trained agent: an agent file or the name of a shipped agent.
    #[arg(long, long_help = agentfile::agent_help())]
    pub agent: PathBuf,
    /// The specification, e.g. "o1 >= .8 & o3 <= .6" (a leading `-` is negation: `-o3`).
    #[arg(allow_hyphen_values = true)]
    pub spec: String,
    /// Draw the spec's reward map with the agent's and the optimal policy into this folder (a
    /// port: the agent's most likely path on the port's map).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Sampled episodes for the sampled score.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Seed of the sampled episodes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs `query`.
pub fn run_query(a: QueryArgs) -> CmdResult {
    check_episodes("--episodes", a.episodes).map_err(|e| Failure::input(format!("error: {e}")))?;
    let (device, _) = backend::device().map_err(Failure::other)?;
    let ag = agentfile::load(&a.agent, &device)?;
    let spec = spec_for_agent(&a.spec, &ag)?;
    let Some(nav) = ag.env.as_nav() else {
        return query_tabular(&a, &ag, &spec, &device);
    };
    let oracle = Oracle::new(nav);
    let ev = LogicEval::new(ag.model.clone(), nav, &ag.meta.vocab, &device)?;
    let rec: EvalRecord = ev
        .evaluate(
            std::slice::from_ref(&spec),
            &oracle,
            ag.meta.step,
            a.episodes,
            a.seed,
        )?
        .remove(0);
    let policy = ev.policies(std::slice::from_ref(&spec))?.remove(0);
    let arrows = nav.map().render_policy(&policy).map_err(Failure::other)?;
    if let Some(dir) = &a.plot {
        plot_query(dir, nav, &spec, &policy, &oracle, &ev, &rec)?;
    }
    if a.json {
        let mut v = scores_json(&spec, &ag, &rec);
        v["policy"] = json!(policy);
        v["policy_arrows"] = json!(arrows.lines().collect::<Vec<_>>());
        println!("{v}");
    } else {
        let n = nav.size();
        print_scores(&spec, &ag, &format!("{n}x{n}"), &rec, a.episodes);
        println!("greedy policy:");
        print!("{arrows}");
    }
    Ok(())
}

/// `query --json`'s fields common to every world: the spec, the agent's step and its scores.
fn scores_json(spec: &Spec, ag: &LoadedAgent, rec: &EvalRecord) -> serde_json::Value {
    json!({
        "spec": spec.to_string(),
        "agent_step": ag.meta.step,
        "exact": rec.exact,
        "normalised": rec.normalised,
        "sampled": rec.sampled,
        "optimum": rec.optimum,
        "random": rec.random,
    })
}

/// `query`'s text output: the spec, the agent in `world`, and its scores.
fn print_scores(spec: &Spec, ag: &LoadedAgent, world: &str, rec: &EvalRecord, episodes: usize) {
    println!("spec:       {spec}");
    println!(
        "agent:      {} ({} steps), {world} with {} objectives",
        ag.meta.label, ag.meta.step, ag.meta.objectives
    );
    println!("exact:      {:.4}", rec.exact);
    println!("optimum:    {:.4}", rec.optimum);
    println!("random:     {:.4}", rec.random);
    println!(
        "normalised: {:.4}  (1 = optimal, 0 = random)",
        rec.normalised
    );
    println!(
        "sampled:    {:.4}  (mean of {episodes} episodes)",
        rec.sampled
    );
}

/// `query` for an agent of a world without a map (the MO-Gymnasium ports): exact scores by the
/// tabular oracle, and the greedy policy's most likely path from the start (a port's state is not
/// one cell, so the path shows what the policy does: each state as MO-Gymnasium's observation,
/// the action, the reward vector).
fn query_tabular(a: &QueryArgs, ag: &LoadedAgent, spec: &Spec, device: &Device) -> CmdResult {
    let world = ag.env.name();
    let specs = std::slice::from_ref(spec);
    let (mut recs, policies) = agentfile::exact_scores(ag, specs, a.episodes, a.seed, device)?;
    let rec = recs.remove(0);
    let reached = policies[0].len();
    let path = morl_env::likely_path(&ag.env, |s| policies[0].action(s));
    if let Some(dir) = &a.plot {
        let title = format!(
            "most likely path: {} steps, normalised {:.2}",
            path.len(),
            rec.normalised
        );
        let panel = paths::port_path(&ag.env, title, &path)
            .ok_or_else(|| Failure::other("a port's path drawn on a navigation grid"))?;
        let figure = format!("{world}: {spec}");
        for f in plot::grid_panels(&dir.join(folder::figure::QUERY), &figure, &[panel], 1)? {
            eprintln!("wrote {}", f.display());
        }
    }
    if a.json {
        let mut v = scores_json(spec, ag, &rec);
        v["env"] = json!(world);
        v["reached_states"] = json!(reached);
        v["likely_path"] = path_json(&ag.env, &path);
        println!("{v}");
    } else {
        print_scores(spec, ag, &world, &rec, a.episodes);
        println!(
            "greedy policy: an action in each of the {reached} states it reaches; its most likely \
             path from the start ({} steps; observation [row, col, ...], action, reward):",
            path.len()
        );
        // A run of identical steps (a policy stuck against a wall) is one line.
        let mut t = 0;
        while t < path.len() {
            let p = &path[t];
            let same = path[t..]
                .iter()
                .take_while(|q| q.state == p.state && q.action == p.action && q.reward == p.reward)
                .count();
            let steps = if same > 1 {
                format!("{t}-{}", t + same - 1)
            } else {
                t.to_string()
            };
            println!(
                "  {steps:>7}  {:?}  action {}  reward {:?}{}",
                ag.env.describe_state(p.state),
                p.action,
                p.reward,
                if path[t + same - 1].terminated {
                    "  (episode ends)"
                } else {
                    ""
                }
            );
            t += same;
        }
    }
    Ok(())
}

fn plot_query(
    dir: &Path,
    nav: &NavEnv,
    spec: &Spec,
    policy: &[usize],
    oracle: &Oracle,
    ev: &LogicEval,
    rec: &EvalRecord,
) -> Result<(), Failure> {
    let rewards = oracle.spec_rewards(spec);
    let opt = oracle.optimum(&rewards);
    let values = ev.state_values(spec)?;
    let panels = vec![
        heatmaps::panel(
            format!("agent policy (normalised {:.2})", rec.normalised),
            nav.map(),
            &rewards,
            Some(policy.to_vec()),
        ),
        heatmaps::panel(
            "optimal policy (oracle)",
            nav.map(),
            &rewards,
            Some(opt.policy),
        ),
        heatmaps::panel("agent's predicted state values", nav.map(), &values, None),
    ];
    let files = plot::grid_panels(
        &dir.join(folder::figure::QUERY),
        &format!("{spec}"),
        &panels,
        3,
    )?;
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::for_objectives;

    #[test]
    fn the_papers_specs_have_counterparts_on_fewer_objectives() {
        assert_eq!(for_objectives("o2 >= 1 & o3", 2), "o1 >= 1 & o2");
        assert_eq!(
            for_objectives("o1 >= .8 & o3 <= .6", 2),
            "o1 >= .8 & o2 <= .6"
        );
        assert_eq!(for_objectives("((-o3 | -o3))", 1), "((-o1 | -o1))");
        assert_eq!(for_objectives("o2 & o13", 2), "o1 & o13");
        assert_eq!(for_objectives("o2 >= 1 & o3", 3), "o2 >= 1 & o3");
    }
}
