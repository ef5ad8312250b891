//! Sampled scores for environments without a [`crate::TabularModel`]: the paper's sampled
//! measure, from seeded episodes of the environment itself.

use spec_lang::CompiledSpec;

use crate::error::{Error, Result};
use crate::grid::vec_env::sub_seed;
use crate::mo_env::{MoEnv, check_reward};

/// The score of each of `episodes` seeded episodes of `env` under the policy `act` (observation
/// → action): episode `i` starts with `reset(Some(sub_seed(seed, i)))` and runs until it is
/// terminated or truncated (at most `horizon()` steps); its score is the sum of the spec's
/// values of the reward vectors, each checked with [`check_reward`].
///
/// # Errors
/// [`Error::SpecObjective`] if `spec` reads an objective `env` does not have;
/// [`Error::RewardRange`] for a reward outside `[0, 1]`; [`Error::PolicyAction`] (naming the
/// episode and the step) for an action `>= n_actions()`.
pub fn sample_env_scores<E: MoEnv + ?Sized>(
    env: &mut E,
    spec: &CompiledSpec,
    episodes: usize,
    seed: u64,
    act: &mut dyn FnMut(&[f32]) -> usize,
) -> Result<Vec<f64>> {
    let k = env.n_objectives();
    if spec.max_objective() > k {
        return Err(Error::SpecObjective {
            objective: spec.max_objective(),
            n_objectives: k,
        });
    }
    let name = env.name();
    let n_actions = env.n_actions();
    let mut obs = vec![0f32; env.obs_dim()];
    let mut reward = vec![0f32; k];
    let mut scores = Vec::with_capacity(episodes);
    for episode in 0..episodes {
        env.reset(Some(sub_seed(seed, episode)), &mut obs);
        let mut score = 0.0;
        for t in 0..env.horizon() {
            let action = act(&obs);
            if action >= n_actions {
                return Err(Error::PolicyAction {
                    env: name,
                    at: format!("at step {t} of episode {episode}"),
                    action,
                    n_actions,
                });
            }
            let (terminated, truncated) = env.step(action, &mut reward, &mut obs);
            check_reward(&name, &reward)?;
            score += spec.eval(&reward) as f64;
            if terminated || truncated {
                break;
            }
        }
        scores.push(score);
    }
    Ok(scores)
}

/// The mean of [`sample_env_scores`]; NaN when `episodes` is 0.
///
/// # Errors
/// As [`sample_env_scores`].
pub fn sample_env_score<E: MoEnv + ?Sized>(
    env: &mut E,
    spec: &CompiledSpec,
    episodes: usize,
    seed: u64,
    act: &mut dyn FnMut(&[f32]) -> usize,
) -> Result<f64> {
    let s = sample_env_scores(env, spec, episodes, seed, act)?;
    Ok(s.iter().sum::<f64>() / s.len() as f64)
}
