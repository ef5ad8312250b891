//! [`World`]: the environment, its exact scorer, the spec splits and the vocabulary a run's
//! configuration names.

use agent::score::scoring::Scorer;
use morl_env::{MoEnv, NavEnv};
use spec_lang::{Spec, Vocab};

use crate::Failure;
use crate::inputs::envs::{self, EnvArgs};
use crate::inputs::specs;
use crate::run::config::ZeroShotConfig;

/// Everything a run needs besides its trainers.
pub struct World {
    /// The environment (with the configured observation kind).
    pub env: morl_env::World,
    /// Its exact scorer (each spec's optimum and random value computed once).
    pub scorer: Scorer<morl_env::World>,
    /// Training specs.
    pub train: Vec<Spec>,
    /// Test specs evaluated.
    pub test: Vec<Spec>,
    /// The vocabulary.
    pub vocab: Vocab,
}

impl World {
    /// Loads the world of a configuration.
    pub fn load(c: &ZeroShotConfig) -> Result<World, Failure> {
        let env = envs::world(
            c.env.as_deref(),
            c.objectives,
            c.map.is_some(),
            c.train.obs,
            || {
                EnvArgs {
                    env: None,
                    size: c.size,
                    objectives: c.objectives,
                    map: c.map.clone(),
                }
                .load_with_obs(c.train.obs)
            },
        )?;
        let k = env.n_objectives();
        let (mut train, mut test) = specs::load_spec_set(k, c.constant_steps)?;
        if c.train_specs > 0 {
            train.truncate(c.train_specs);
        }
        test.truncate(c.test_specs);
        Ok(World {
            scorer: Scorer::new(env.clone())?,
            env,
            train,
            test,
            vocab: Vocab::new(k),
        })
    }

    /// The navigation environment, for the commands that draw grids (an input error naming the
    /// world otherwise).
    pub fn nav(&self) -> Result<&NavEnv, Failure> {
        self.env
            .as_nav()
            .ok_or_else(|| envs::not_nav(&self.env.name()))
    }
}
