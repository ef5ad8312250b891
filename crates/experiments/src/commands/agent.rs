//! Commands that look inside one trained agent: `policies` (greedy policies beside the oracle's)
//! and `query` (any spec typed on the command line) of an agent of any kind, `encodings` (value
//! maps along an interpolation, t-SNE of equivalent specs, value maps of equivalent specs) of a
//! logic agent.

use std::path::{Path, PathBuf};
use std::time::Instant;

use agent::learn::train::{Logic, Trainer};
use agent::query::{Answer, QueryAgent, path_json};
use burn::tensor::Device;
use clap::Args;
use morl_env::{MoEnv, NavEnv, Oracle};
use serde::{Deserialize, Serialize};
use serde_json::json;
use spec_lang::Spec;

use crate::figures::plot::{self, GridPanel, PointGroup};
use crate::figures::{heatmaps, paths, tsne};
use crate::inputs::agentfile::{self, AgentMeta, AnyAgent};
use crate::inputs::specs;
use crate::results::metrics::{self, rows_of};
use crate::results::stats;
use crate::run::config::ZeroShotConfig;
use crate::run::experiment;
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
fn train_agent(c: &AgentStudyConfig, dir: &RunDir, device: &Device) -> Result<AnyAgent, Failure> {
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
    agentfile::load_any(&path, device)
}

/// What a study works with: its configuration, run folder, agent (with its world's scorer and
/// its navigation world) and specs.
struct Study {
    c: AgentStudyConfig,
    dir: RunDir,
    q: QueryAgent,
    /// The agent's navigation world (`None`: a port, whose policies are drawn as paths).
    nav: Option<NavEnv>,
    specs: Vec<Spec>,
    /// Whether the specs were given (`--spec` or the configuration), not the paper's defaults.
    specs_given: bool,
}

/// A study's configuration, agent, specs and run folder. Every input (flags, configuration,
/// agent file, specs, world) is checked before the run folder is touched (a given agent must be
/// a logic agent when `logic_only`: the study reads its encodings); the agent is trained
/// afterwards when none is given.
fn study_setup(a: &StudyArgs, name: &str, logic_only: bool) -> Result<Study, Failure> {
    let mut c: AgentStudyConfig = settings::resolve_with(&a.common, |c: &mut AgentStudyConfig| {
        experiment::flag(&mut c.agent, &a.agent);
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
            let ag = agentfile::load_any(p, &device)?;
            if logic_only {
                agentfile::needs_logic(&format!("`{name}`"), p, &ag)?;
            }
            Ok::<_, Failure>(ag)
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
        .map(|s| specs::parse_for_vocab(s, objectives, &vocab))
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
        q: QueryAgent::new(ag, device)?,
        nav,
        specs,
        specs_given,
    })
}

/// Runs `policies`.
pub fn run_policies(a: StudyArgs) -> CmdResult {
    let start = Instant::now();
    let Study {
        c,
        dir,
        q,
        nav,
        specs,
        ..
    } = study_setup(&a, "policies", false)?;
    let ag = q.agent();
    let answers = q.answers(&specs, c.episodes, c.seed)?;
    let mut panels = Vec::new();
    let mut out_json = Vec::new();
    let title = match &nav {
        Some(nav) => {
            let oracle = Oracle::new(nav);
            for (spec, ans) in specs.iter().zip(&answers) {
                let policy = nav_cells(ans)?;
                let rewards = oracle.spec_rewards(spec);
                let opt = oracle.optimum(&rewards);
                panels.push(heatmaps::panel(
                    format!("{spec}: agent (normalised {:.2})", ans.record.normalised),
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
                    "scores": ans.record,
                    "policy": policy,
                    "optimal_policy": opt.policy,
                    "policy_arrows": nav.map().render_policy(&policy).map_err(Failure::other)?.lines().collect::<Vec<_>>(),
                }));
            }
            "Agent policy (left), optimal policy (right)".to_string()
        }
        // A port: the agent's most likely path for each spec on the port's map, scored exactly.
        None => {
            for (spec, ans) in specs.iter().zip(&answers) {
                let title = format!("{spec}: normalised {:.2}", ans.record.normalised);
                panels.extend(paths::port_path(&ag.env, title, &ans.path));
                out_json.push(json!({
                    "spec": spec.to_string(),
                    "scores": ans.record,
                    "likely_path": path_json(&ag.env, &ans.path),
                }));
            }
            format!("{}: the agent's most likely path per spec", ag.env.name())
        }
    };
    let cols = if nav.is_some() {
        2
    } else {
        panels.len().min(3)
    };
    let files = plot::grid_panels(&dir.path(folder::figure::POLICIES), &title, &panels, cols)?;
    let records: Vec<_> = answers.iter().map(|x| x.record.clone()).collect();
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

/// A navigation agent's greedy action per cell (every cell is a start, so every cell is reached).
fn nav_cells(ans: &Answer) -> Result<Vec<usize>, Failure> {
    ans.cells
        .clone()
        .ok_or_else(|| Failure::other("a navigation policy that misses a cell"))
}

/// The panel of an encoding vector: on a navigation grid the predicted state value of every
/// cell; in a port the most likely path of the greedy policy under it.
fn encoding_panel(
    q: &QueryAgent,
    nav: Option<&NavEnv>,
    title: String,
    enc: &[f32],
) -> Result<GridPanel, Failure> {
    match nav {
        Some(nav) => {
            let cells: Vec<usize> = (0..nav.n_cells()).collect();
            let values = q.encoding_values(&cells, enc)?;
            Ok(heatmaps::panel(title, nav.map(), &values, None))
        }
        None => {
            let policy = q.encoding_policy(enc)?;
            let path = morl_env::likely_path(&q.agent().env, |s| policy.action(s));
            paths::port_path(&q.agent().env, title, &path)
                .ok_or_else(|| Failure::other("a port's path drawn on a navigation grid"))
        }
    }
}

/// Runs `encodings`.
pub fn run_encodings(a: StudyArgs) -> CmdResult {
    let start = Instant::now();
    let Study {
        c,
        dir,
        q,
        nav,
        specs_given,
        ..
    } = study_setup(&a, "encodings", true)?;
    let ag = q.agent();
    let nav = nav.as_ref();
    let k_obj = ag.meta.objectives;
    let on_world = |t: &str| for_objectives(t, k_obj);
    let encodings = |texts: &[String]| q.encodings(texts);
    // What a panel shows: a grid's predicted state values, a port's most likely path.
    let shown = if nav.is_some() {
        "Predicted state values"
    } else {
        "Most likely paths"
    };
    let mut files = Vec::new();

    // 1. Interpolation between the encodings of -o3 and o3 (o2 and o1 on smaller worlds).
    let (neg, pos) = (on_world("-o3"), on_world("o3"));
    let ends = encodings(&[neg.clone(), pos.clone()])?;
    let k = c.interpolation_steps;
    let mut panels = Vec::new();
    for i in 0..k {
        let t = i as f32 / (k - 1) as f32;
        let enc: Vec<f32> = ends[0]
            .iter()
            .zip(&ends[1])
            .map(|(x, y)| (1.0 - t) * x + t * y)
            .collect();
        let title = format!("{:.2}·enc({neg}) + {:.2}·enc({pos})", 1.0 - t, t);
        panels.push(encoding_panel(&q, nav, title, &enc)?);
    }
    files.extend(plot::grid_panels(
        &dir.path(folder::figure::INTERPOLATION),
        &format!("{shown} along the encodings from {neg} to {pos}"),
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
    let encs = encodings(&texts)?;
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
    let eq_enc = encodings(&eq)?;
    // The value maps compared: a grid's every cell; a port's states that the first spec's
    // greedy policy reaches (a port has up to 593,920 states).
    let states: Vec<usize> = match nav {
        Some(nav) => (0..nav.n_cells()).collect(),
        None => q.encoding_policy(&eq_enc[0])?.states().to_vec(),
    };
    let maps: Vec<Vec<f32>> = eq_enc
        .iter()
        .map(|e| q.encoding_values(&states, e))
        .collect::<Result<_, _>>()?;
    let panels: Vec<GridPanel> = eq
        .iter()
        .zip(&eq_enc)
        .enumerate()
        .map(|(i, (t, e))| {
            let title = format!("{}) {t}", (b'A' + i as u8) as char);
            encoding_panel(&q, nav, title, e)
        })
        .collect::<Result<_, _>>()?;
    files.extend(plot::grid_panels(
        &dir.path(folder::figure::EQUIVALENT),
        &if specs_given {
            format!("{shown} of the given specs")
        } else {
            format!("{shown} of four equivalent specs")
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
    let over = if nav.is_some() {
        "cells"
    } else {
        "the states the first reaches"
    };
    println!("{which}: max |value difference| from the first over {over} {max_diff:.4}");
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
    let q = QueryAgent::new(agentfile::load_any(&a.agent, &device)?, device)?;
    let spec = specs::parse_for_agent(&a.spec, q.agent())?;
    let ans = q.answer(&spec, a.episodes, a.seed)?;
    if let Some(dir) = &a.plot {
        plot_query(dir, &q, &spec, &ans)?;
    }
    if a.json {
        println!("{}", q.answer_json(&spec, &ans)?);
        return Ok(());
    }
    let ag = q.agent();
    let rec = &ans.record;
    let world = match ag.env.as_nav() {
        Some(nav) => format!("{0}x{0}", nav.size()),
        None => ag.env.name(),
    };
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
        "sampled:    {:.4}  (mean of {} episodes)",
        rec.sampled, a.episodes
    );
    match ag.env.as_nav() {
        Some(nav) => {
            println!("greedy policy:");
            let arrows = nav.map().render_policy(&nav_cells(&ans)?);
            print!("{}", arrows.map_err(Failure::other)?);
        }
        None => print_path(&ag.env, &ans),
    }
    Ok(())
}

/// A port's greedy policy as text: how many states it reaches and its most likely path from the
/// start (a port's state is not one cell; each state as MO-Gymnasium's observation, the action,
/// the reward vector).
fn print_path(world: &morl_env::World, ans: &Answer) {
    let path = &ans.path;
    println!(
        "greedy policy: an action in each of the {} states it reaches; its most likely path \
         from the start ({} steps; observation [row, col, ...], action, reward):",
        ans.policy.len(),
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
            world.describe_state(p.state),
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

/// `query --plot`: a grid's reward map with the agent's and the optimal policy and the agent's
/// predicted state values; a port's most likely path on its map.
fn plot_query(dir: &Path, q: &QueryAgent, spec: &Spec, ans: &Answer) -> Result<(), Failure> {
    let ag = q.agent();
    let normalised = ans.record.normalised;
    let (title, panels) = match ag.env.as_nav() {
        Some(nav) => {
            let oracle = Oracle::new(nav);
            let rewards = oracle.spec_rewards(spec);
            let opt = oracle.optimum(&rewards);
            let cells: Vec<usize> = (0..nav.n_cells()).collect();
            let values = q.spec_values(&cells, spec)?;
            let panels = vec![
                heatmaps::panel(
                    format!("agent policy (normalised {normalised:.2})"),
                    nav.map(),
                    &rewards,
                    Some(nav_cells(ans)?),
                ),
                heatmaps::panel(
                    "optimal policy (oracle)",
                    nav.map(),
                    &rewards,
                    Some(opt.policy),
                ),
                heatmaps::panel("agent's predicted state values", nav.map(), &values, None),
            ];
            (spec.to_string(), panels)
        }
        None => {
            let title = format!(
                "most likely path: {} steps, normalised {normalised:.2}",
                ans.path.len()
            );
            let panel = paths::port_path(&ag.env, title, &ans.path)
                .ok_or_else(|| Failure::other("a port's path drawn on a navigation grid"))?;
            (format!("{}: {spec}", ag.env.name()), vec![panel])
        }
    };
    let cols = panels.len();
    for f in plot::grid_panels(&dir.join(folder::figure::QUERY), &title, &panels, cols)? {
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
