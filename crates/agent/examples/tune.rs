//! Trains the logic agent with a given configuration and prints its learning curve
//! (steps → mean / median normalised score on held-out test specs, exact oracle).
//!
//! ```text
//! cargo run --release -p agent --example tune -- [--size 12] [--objectives 3] [--steps 100000]
//!     [--eval-every 10000] [--test 100] [--set-seed 0] [--count 50000] [--cfg '{"gamma": 0.97}']
//! cargo run --release -p agent --example tune -- --ceiling 0.9,0.95,0.97,0.99
//! ```
//! `--cfg` takes a JSON object of `TrainConfig` fields (missing fields keep their defaults).
//! `--ceiling` prints, per γ, the normalised score of the greedy policy of the exact discounted
//! optimal Q (the best a perfect DQN at that γ could do) instead of training.

use std::time::Instant;

use agent::learn::config::TrainConfig;
use agent::learn::train::{Logic, Trainer};
use agent::score::record::summarise;
use agent::score::scoring::Scorer;
use burn::tensor::Device;
use morl_env::{GridMap, NavEnv, Oracle};
use spec_lang::Vocab;

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |n: &str, d: usize| arg(&args, n).map_or(d, |v| v.parse().expect("a number"));
    let size = get("--size", 12);
    let k = get("--objectives", 3);
    let count = get("--count", 50_000);
    let n_test = get("--test", 100);
    let set_seed = get("--set-seed", 0) as u64;
    let mut cfg = match arg(&args, "--cfg") {
        Some(j) => TrainConfig::from_json(&j).expect("valid config JSON"),
        None => TrainConfig::default(),
    };
    if let Some(s) = arg(&args, "--steps") {
        cfg.total_steps = s.parse().expect("a number");
    }
    let eval_every = get("--eval-every", 10_000);

    let t0 = Instant::now();
    let set = spec_lang::spec_set(k, count, set_seed);
    let test: Vec<_> = set.test.iter().take(n_test).cloned().collect();
    let env = NavEnv::new(GridMap::builtin(size).expect("builtin map"), k, cfg.obs).expect("env");
    let oracle = Oracle::new(&env);
    eprintln!(
        "# {size}x{size}/{k}: {} train, {} test specs ({:.1}s)",
        set.train.len(),
        test.len(),
        t0.elapsed().as_secs_f64()
    );

    if args.iter().any(|a| a == "--list") {
        for s in &test {
            let r = oracle.spec_rewards(s);
            let opt = oracle.optimum(&r).value;
            let rnd = oracle.random(&r);
            println!("{:>8.3} {:>8.3} {:>8.3}  {}", opt, rnd, opt - rnd, s);
        }
        return;
    }
    if let Some(gs) = arg(&args, "--ceiling") {
        for g in gs.split(',') {
            let gamma: f64 = g.parse().expect("a number");
            let mut v: Vec<f64> = test
                .iter()
                .map(|s| {
                    let r = oracle.spec_rewards(s);
                    let q = oracle.q_discounted(&r, gamma);
                    let pol: Vec<usize> = q
                        .iter()
                        .map(|row| {
                            (0..4).fold(0, |b, a| if row[a] > row[b] + 1e-12 { a } else { b })
                        })
                        .collect();
                    oracle.normalised(&r, &pol)
                })
                .collect();
            v.sort_by(f64::total_cmp);
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            println!(
                "gamma {gamma}: ceiling mean {mean:.4} median {:.4} min {:.4}",
                v[v.len() / 2],
                v[0]
            );
        }
        return;
    }

    println!("# cfg {}", serde_json::to_string(&cfg).expect("json"));
    let device = Device::flex();
    let vocab = Vocab::new(k);
    let logic = Logic::new(&set.train, &vocab).expect("specs");
    let mut trainer = Trainer::new(&env, logic, &cfg, &device).expect("trainer");
    let scorer = Scorer::new(env.clone()).expect("scorer");
    let start = Instant::now();
    let mut done = 0;
    while done < cfg.total_steps {
        let chunk = eval_every.min(cfg.total_steps - done);
        trainer.run(chunk, &mut |_| {}).expect("training");
        done += chunk;
        let train_s = start.elapsed().as_secs_f64();
        let policies = scorer
            .logic_policies(&trainer.model(), &vocab, &test, &device)
            .expect("policies");
        let recs = scorer
            .score(&test, &policies, done, 0, 0)
            .expect("evaluation");
        let s = summarise(&recs);
        let p = trainer.progress();
        println!(
            "step {done:>7}  mean {:.4}  median {:.4}  min {:.3}  L {:>3}  loss {:.4}  updates {}  {:.0} steps/s  {:.1} upd/s  ({:.0}s)",
            s.mean,
            s.median,
            s.min,
            p.curriculum_len,
            p.loss.unwrap_or(f32::NAN),
            p.updates,
            done as f64 / train_s,
            p.updates as f64 / train_s,
            train_s
        );
    }
}
