//! `env show`, `env dump` and `oracle`.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use morl_env::{MoEnv, NavEnv, ObsKind, Oracle, RewardTable, TabularOracle, World, objective_name};
use serde_json::json;
use spec_lang::CompiledSpec;

use crate::figures::plot::{self, GridPanel};
use crate::figures::{heatmaps, paths};
use crate::inputs::envs::EnvArgs;
use crate::inputs::specs;
use crate::run::settings;
use crate::{CmdResult, Failure, files};

/// Work with an environment.
#[derive(Subcommand, Debug)]
pub enum EnvCmd {
    /// Draw the reward map of each objective as a heat map (a port: its map) (PNG + SVG).
    Show(ShowArgs),
    /// Write the reward table (cell → reward vector) and the map.
    Dump(DumpArgs),
}

/// `env show`.
#[derive(Args, Debug)]
pub struct ShowArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    /// Output folder (default `runs/env-show`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `env dump`.
#[derive(Args, Debug)]
pub struct DumpArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    /// Print JSON (`{"size", "objectives", "map", "cells": [{cell, row, col, kind, reward}]}`).
    #[arg(long)]
    pub json: bool,
    /// Write to this file (atomically) instead of stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `oracle`.
#[derive(Args, Debug)]
pub struct OracleArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    /// The specification, e.g. "o2 >= 1 & o3" (a leading `-` is negation: `-o3`).
    #[arg(long, allow_hyphen_values = true)]
    pub spec: String,
    /// Print one JSON object `{"spec", "optimum", "random", "policy", ...}` on stdout.
    #[arg(long)]
    pub json: bool,
    /// Also draw the spec's reward map with the optimal policy into this folder.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// The reward of objective `i` (1-based) per cell.
fn objective_rewards(env: &NavEnv, i: usize) -> Vec<f32> {
    env.rewards()
        .chunks(env.n_objectives())
        .map(|r| r[i - 1])
        .collect()
}

/// Runs an `env` subcommand.
pub fn run_env(cmd: EnvCmd) -> CmdResult {
    match cmd {
        EnvCmd::Show(a) => show(a),
        EnvCmd::Dump(a) => dump(a),
    }
}

fn show(a: ShowArgs) -> CmdResult {
    let out = settings::out_dir(&a.out, "env-show");
    let env = match a.env.load_world(ObsKind::OneHot)? {
        World::Nav(env) => env,
        port => return show_port(&port, &out),
    };
    let n = env.size();
    let panels: Vec<GridPanel> = (1..=env.n_objectives())
        .map(|i| GridPanel {
            range: Some((0.0, 1.0)),
            ..heatmaps::panel(
                format!("o{i}: {}", objective_name(i)),
                env.map(),
                &objective_rewards(&env, i),
                None,
            )
        })
        .collect();
    let stem = out.join(format!("env-{n}x{n}-{}obj", env.n_objectives()));
    let files = plot::grid_panels(
        &stem,
        &format!(
            "{n}x{n} navigation, {} objectives (darker = higher reward)",
            env.n_objectives()
        ),
        &panels,
        panels.len().min(3),
    )?;
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// `env show` of a port: one panel per objective, its map with the cells of what the
/// objective counts shaded (a port's rewards come from what is collected, not from each cell
/// entered).
fn show_port(world: &World, out: &std::path::Path) -> CmdResult {
    let name = world.name();
    let panels = paths::port_objectives(world)
        .ok_or_else(|| Failure::other("a navigation grid drawn as a port"))?;
    let files = plot::grid_panels(
        &out.join(format!("env-{name}")),
        &format!("{name}: where each objective's reward comes from"),
        &panels,
        panels.len(),
    )?;
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn dump(a: DumpArgs) -> CmdResult {
    let env = a.env.load()?;
    let table = RewardTable::new(env.map(), env.n_objectives())
        .map_err(|e| Failure::input(format!("error: {e}")))?;
    let text = if a.json {
        let mut s = serde_json::to_string_pretty(&table).map_err(Failure::other)?;
        s.push('\n');
        s
    } else {
        let mut s = format!("{}\n", env.map());
        let names: Vec<String> = (1..=env.n_objectives())
            .map(|i| format!("o{i}:{}", objective_name(i)))
            .collect();
        s.push_str(&format!("cell row col kind {}\n", names.join(" ")));
        for c in &table.cells {
            let r: Vec<String> = c.reward.iter().map(|v| format!("{v:.4}")).collect();
            s.push_str(&format!(
                "{} {} {} {} {}\n",
                c.cell,
                c.row,
                c.col,
                c.kind.symbol(),
                r.join(" ")
            ));
        }
        s
    };
    match a.out {
        Some(path) => {
            files::write_file(&path, text.as_bytes())?;
            eprintln!("wrote {}", path.display());
        }
        None => print!("{text}"),
    }
    Ok(())
}

/// Runs `oracle`.
pub fn run_oracle(a: OracleArgs) -> CmdResult {
    let world = a.env.load_world(ObsKind::OneHot)?;
    let env = match world {
        World::Nav(env) => env,
        other => return tabular_oracle(&a, &other),
    };
    let spec = specs::parse_spec(&a.spec, Some(env.n_objectives()))?;
    let oracle = Oracle::new(&env);
    let rewards = oracle.spec_rewards(&spec);
    let solution = oracle.optimum(&rewards);
    let random = oracle.random(&rewards);
    let stationary = oracle.evaluate(&rewards, &solution.policy);
    let arrows = env
        .map()
        .render_policy(&solution.policy)
        .map_err(Failure::other)?;
    if let Some(dir) = &a.plot {
        let panel = GridPanel {
            range: Some((0.0, 1.0)),
            ..heatmaps::panel(
                format!("{spec}: reward and optimal policy"),
                env.map(),
                &rewards,
                Some(solution.policy.clone()),
            )
        };
        let files = plot::grid_panels(
            &dir.join(crate::run::folder::figure::ORACLE),
            "oracle",
            &[panel],
            1,
        )?;
        for f in files {
            eprintln!("wrote {}", f.display());
        }
    }
    if a.json {
        println!(
            "{}",
            json!({
                "spec": spec.to_string(),
                "size": env.size(),
                "objectives": env.n_objectives(),
                "horizon": env.horizon(),
                "optimum": solution.value,
                "random": random,
                "stationary_policy_value": stationary,
                "policy": solution.policy,
                "policy_arrows": arrows.lines().collect::<Vec<_>>(),
            })
        );
    } else {
        println!("spec:      {spec}");
        println!(
            "env:       {n}x{n}, {k} objectives, horizon {h}",
            n = env.size(),
            k = env.n_objectives(),
            h = env.horizon()
        );
        println!("optimum:   {:.4}", solution.value);
        println!("random:    {random:.4}");
        println!("stationary optimal-at-t0 policy: {stationary:.4}");
        println!("optimal policy (t = 0):");
        print!("{arrows}");
    }
    Ok(())
}

/// `oracle` in a world without a grid to draw: the exact optimum and uniform-random value over
/// the states reachable within the horizon.
fn tabular_oracle(a: &OracleArgs, world: &World) -> CmdResult {
    if a.plot.is_some() {
        return Err(Failure::input(format!(
            "error: --plot draws navigation grids; `{}` has none",
            world.name()
        )));
    }
    let spec = specs::parse_spec(&a.spec, Some(world.n_objectives()))?;
    let start = std::time::Instant::now();
    let oracle = TabularOracle::new(world).map_err(Failure::other)?;
    let built = start.elapsed().as_secs_f64();
    let compiled = CompiledSpec::new(&spec);
    let (optimum, random) = oracle.optimum_and_random(&compiled);
    let solved = start.elapsed().as_secs_f64() - built;
    let names = world.objective_names();
    if a.json {
        println!(
            "{}",
            json!({
                "spec": spec.to_string(),
                "env": world.name(),
                "objectives": world.n_objectives(),
                "objective_names": names,
                "horizon": world.horizon(),
                "optimum": optimum,
                "random": random,
                "reachable_states": oracle.n_reached(),
                "build_seconds": built,
                "solve_seconds": solved,
            })
        );
    } else {
        println!("spec:      {spec}");
        println!(
            "env:       {}, {} objectives ({}), horizon {}",
            world.name(),
            world.n_objectives(),
            names.join(", "),
            world.horizon()
        );
        println!("optimum:   {optimum:.4}");
        println!("random:    {random:.4}");
        println!(
            "solved over {} reachable states ({built:.2} s to build, {solved:.2} s to solve)",
            oracle.n_reached()
        );
    }
    Ok(())
}
