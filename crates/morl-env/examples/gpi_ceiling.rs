//! The exact GPI ceiling of a world's spec fingerprints: the successor features of K policies,
//! each discount-γ-optimal for one training spec, and GPI over them for each test spec, scored
//! exactly as the project scores (finite horizon, start distribution, normalised), with no
//! learning.
//!
//! ```text
//! cargo run --release -p morl-env --example gpi_ceiling -- --env four-room --k 5,10,20,50 \
//!     [--gamma 0.95] [--test 50] [--objectives 3] [--tol 1e-9] [--cap 4096]
//! ```
//!
//! The specs are `zero-shot`'s for the world: the first K of the training split and the first
//! `--test` of the test split of the shipped set `assets/specs/o{objectives}-{count}` (tenths).
//! Each row gives the mean, median and least normalised score over the test specs and the wall
//! time of the GPI policies; the last row is each test spec's own discount-γ-optimal policy.

use std::path::{Path, PathBuf};
use std::time::Instant;

use morl_env::{
    DiscountedModel, MoEnv, ObsKind, SuccessorFeatures, TabularOracle, World, fingerprint,
    normalise,
};
use spec_lang::{CompiledSpec, Spec};

/// The command line.
struct Args {
    env: String,
    ks: Vec<usize>,
    gamma: f64,
    test: usize,
    objectives: Option<usize>,
    tol: f64,
    cap: usize,
}

const USAGE: &str = "usage: gpi_ceiling --env <world> --k 5,10,20,50 [--gamma 0.95] [--test 50] \
                     [--objectives N] [--tol 1e-9] [--cap 4096]";

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        env: String::new(),
        ks: Vec::new(),
        gamma: 0.95,
        test: 50,
        objectives: None,
        tol: 1e-9,
        cap: 4096,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let value = it
            .next()
            .ok_or_else(|| format!("{flag} needs a value\n{USAGE}"))?;
        let bad = |e: &dyn std::fmt::Display| format!("{flag} {value}: {e}\n{USAGE}");
        match flag.as_str() {
            "--env" => args.env = value.clone(),
            "--k" => {
                args.ks = value
                    .split(',')
                    .map(|k| k.trim().parse::<usize>().map_err(|e| bad(&e)))
                    .collect::<Result<_, _>>()?
            }
            "--gamma" => args.gamma = value.parse().map_err(|e| bad(&e))?,
            "--test" => args.test = value.parse().map_err(|e| bad(&e))?,
            "--objectives" => args.objectives = Some(value.parse().map_err(|e| bad(&e))?),
            "--tol" => args.tol = value.parse().map_err(|e| bad(&e))?,
            "--cap" => args.cap = value.parse().map_err(|e| bad(&e))?,
            _ => return Err(format!("unknown option {flag}\n{USAGE}")),
        }
    }
    if args.env.is_empty() || args.ks.is_empty() || args.ks.contains(&0) || args.test == 0 {
        return Err(format!(
            "--env, --k (each >= 1) and --test >= 1 are needed\n{USAGE}"
        ));
    }
    if args.tol.is_nan() || args.tol <= 0.0 {
        return Err(format!("--tol must be positive\n{USAGE}"));
    }
    Ok(args)
}

/// The shipped spec file `o{k}-{count}.{split}.txt` (constants in tenths) of `k` objectives.
fn spec_file(k: usize, split: &str) -> Result<PathBuf, String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/specs");
    let prefix = format!("o{k}-");
    let suffix = format!(".{split}.txt");
    let entries = std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let count = name
            .strip_prefix(&prefix)
            .and_then(|rest| rest.strip_suffix(&suffix));
        if count.is_some_and(|c| !c.is_empty() && c.bytes().all(|b| b.is_ascii_digit())) {
            return Ok(entry.path());
        }
    }
    Err(format!(
        "no spec set o{k}-<count>{suffix} in {}",
        dir.display()
    ))
}

/// The first `count` specs of a spec file (blank lines and `#` comments skipped).
fn read_specs(path: &Path, k: usize, count: usize) -> Result<Vec<Spec>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .take(count)
        .map(|l| spec_lang::parse_for(l, k).map_err(|e| format!("{}: {l}: {e:?}", path.display())))
        .collect()
}

/// Mean, median and least of `xs`.
fn summary(xs: &[f64]) -> (f64, f64, f64) {
    let mut s = xs.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let median = if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    };
    (s.iter().sum::<f64>() / n as f64, median, s[0])
}

fn run(a: &Args) -> Result<(), String> {
    let e = |e: morl_env::Error| e.to_string();
    let world = World::by_name(&a.env, a.objectives, ObsKind::OneHot).map_err(e)?;
    let k = world.n_objectives();
    let t = Instant::now();
    let model = DiscountedModel::new(&world, a.cap).map_err(e)?;
    let oracle = TabularOracle::new(&world).map_err(e)?;
    println!(
        "{}: {} objectives, {} reachable states ({} within the horizon {}), alphabet of {} vectors {}; {:.1} s",
        world.name(),
        k,
        model.n_reached(),
        oracle.n_reached(),
        world.horizon(),
        model.alphabet().len(),
        // The vectors themselves when few (a grid has one per distinct cell).
        if model.alphabet().len() <= 16 {
            format!("{:?}", model.alphabet().vectors().collect::<Vec<_>>())
        } else {
            "(not shown)".into()
        },
        t.elapsed().as_secs_f64()
    );
    let k_max = a.ks.iter().copied().max().unwrap_or(0);
    let train = read_specs(&spec_file(k, "train")?, k, k_max)?;
    let test = read_specs(&spec_file(k, "test")?, k, a.test)?;
    if train.len() < k_max {
        return Err(format!("only {} training specs", train.len()));
    }
    let weights = |s: &Spec| fingerprint(&CompiledSpec::new(s), model.alphabet());

    let t = Instant::now();
    let sfs: Vec<SuccessorFeatures> = train
        .iter()
        .map(|s| {
            let policy = model.optimal_policy(&weights(s), a.gamma, a.tol)?;
            model.successor_features(&policy, a.gamma, a.tol)
        })
        .collect::<Result<_, _>>()
        .map_err(e)?;
    println!(
        "successor features of {k_max} training specs' discount-{}-optimal policies: {:.1} s ({} MiB)",
        a.gamma,
        t.elapsed().as_secs_f64(),
        (sfs.len() * model.n_reached() * model.alphabet().len() * 4) >> 20
    );

    // scores[i][j]: row i (the Ks, then each spec's own policy), test spec j.
    let mut scores = vec![Vec::with_capacity(test.len()); a.ks.len() + 1];
    let mut gpi_secs = vec![0.0; a.ks.len() + 1];
    let (mut own_secs, mut score_secs) = (0.0, 0.0);
    for spec in &test {
        let w = weights(spec);
        let mut policies = Vec::with_capacity(a.ks.len() + 1);
        for (i, &kk) in a.ks.iter().enumerate() {
            let t = Instant::now();
            policies.push(model.gpi_policy(&sfs[..kk], &w));
            gpi_secs[i] += t.elapsed().as_secs_f64();
        }
        let t_own = Instant::now();
        policies.push(model.optimal_policy(&w, a.gamma, a.tol).map_err(e)?);
        own_secs += t_own.elapsed().as_secs_f64();
        let t_score = Instant::now();
        let compiled = CompiledSpec::new(spec);
        let (best, random) = oracle.optimum_and_random(&compiled);
        let reached = model.reached_policies(&oracle, &policies).map_err(e)?;
        for (row, p) in scores.iter_mut().zip(&reached) {
            row.push(normalise(oracle.evaluate(&compiled, p), best, random));
        }
        score_secs += t_score.elapsed().as_secs_f64();
    }
    gpi_secs[a.ks.len()] = own_secs;
    println!(
        "\n{} test specs, γ = {}, tol = {}; exact normalised scores (scoring: {:.1} s)\n",
        test.len(),
        a.gamma,
        a.tol,
        score_secs
    );
    println!("| policy | mean | median | min | wall s |");
    println!("|---|---|---|---|---|");
    let names =
        a.ks.iter()
            .map(|k| format!("GPI, K = {k}"))
            .chain(std::iter::once(format!("own discount-{}-optimal", a.gamma)));
    for ((name, row), secs) in names.zip(&scores).zip(&gpi_secs) {
        let (mean, median, min) = summary(row);
        println!("| {name} | {mean:.4} | {median:.4} | {min:.4} | {secs:.1} |");
    }
    Ok(())
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(msg) => {
            eprintln!("{msg}");
            std::process::exit(2);
        }
    };
    if let Err(msg) = run(&args) {
        eprintln!("error: {msg}");
        std::process::exit(2);
    }
}
