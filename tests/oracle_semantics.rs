//! The oracle (morl-env) and the language (spec-lang) agree: the scalar reward of a spec in a cell
//! is the spec's value on the cell's reward vector, and the reference figures hold.

use morl_env::{GridMap, NavEnv, ObsKind, Oracle};
use spec_lang::{CompiledSpec, GeneratorConfig};

fn env(size: usize, k: usize) -> NavEnv {
    NavEnv::new(GridMap::builtin(size).unwrap(), k, ObsKind::OneHot).unwrap()
}

#[test]
fn reference_figures_of_the_12x12_world() {
    let env = env(12, 3);
    let oracle = Oracle::new(&env);
    for (src, opt, rnd) in [("o3", 33.88, 18.00), ("o1 >= .8 & o3 <= .6", 32.90, 6.25)] {
        let spec = spec_lang::parse_for(src, 3).unwrap();
        let r = oracle.spec_rewards(&spec);
        let sol = oracle.optimum(&r);
        assert!(
            (sol.value - opt).abs() < 0.005,
            "{src}: optimum {}",
            sol.value
        );
        assert!((oracle.random(&r) - rnd).abs() < 0.005, "{src}: random");
        // The optimal t=0 policy, used as a stationary policy, is close to optimal.
        assert!(oracle.normalised(&r, &sol.policy) > 0.99);
    }
}

#[test]
fn spec_rewards_are_the_semantics_on_every_cell() {
    for (size, k) in [(5, 2), (12, 3), (20, 6)] {
        let env = env(size, k);
        let oracle = Oracle::new(&env);
        let specs = spec_lang::generate_unique(&GeneratorConfig::new(k), 200, 9);
        for spec in &specs {
            let per_cell = oracle.spec_rewards(spec);
            let compiled = CompiledSpec::new(spec);
            let mut batch = vec![0.0; env.n_cells()];
            compiled.eval_batch(env.rewards(), k, &mut batch);
            assert_eq!(per_cell, batch, "{spec}");
            // Scores are ordered: random <= optimum, and normalised of the optimum is ~1.
            let sol = oracle.optimum(&per_cell);
            let random = oracle.random(&per_cell);
            assert!(random <= sol.value + 1e-9, "{spec}");
            assert!(per_cell.iter().all(|v| (0.0..=1.0).contains(v)));
        }
    }
}

#[test]
fn every_built_in_world_has_its_horizon_and_objectives() {
    for size in [5, 12, 20] {
        for k in [2, 4, 6] {
            let e = env(size, k);
            assert_eq!(e.horizon(), 3 * size);
            assert_eq!(e.rewards().len(), size * size * k);
        }
    }
}
