//! [`World`]: the environment, oracle, spec splits and vocabulary a run's configuration names.

use morl_env::{NavEnv, Oracle};
use spec_lang::{Spec, Vocab};

use crate::envs::EnvArgs;
use crate::zero_shot::ZeroShotConfig;
use crate::{Failure, specs};

/// The environment, spec sets and oracle of a configuration.
pub struct World {
    /// The environment (with the configured observation kind).
    pub env: NavEnv,
    /// Its oracle.
    pub oracle: Oracle,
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
        let env = EnvArgs {
            size: c.size,
            objectives: c.objectives,
            map: c.map.clone(),
        }
        .load_with_obs(c.train.obs)?;
        let (mut train, mut test) = specs::load_spec_set(c.objectives)?;
        if c.train_specs > 0 {
            train.truncate(c.train_specs);
        }
        test.truncate(c.test_specs);
        Ok(World {
            oracle: Oracle::new(&env),
            env,
            train,
            test,
            vocab: Vocab::new(c.objectives),
        })
    }
}
