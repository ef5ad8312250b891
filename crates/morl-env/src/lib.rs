//! Multi-objective grid-world navigation environments and their exact oracle.
//!
//! The paper's navigation environments (its figures "navigation environment" and "small and
//! large environments") are only drawn, not defined, in its text; the definitions below are
//! ours and are the reference for this workspace.
//!
//! # Maps
//! Square ASCII maps ([`GridMap`]): `.` plain, `#` road, `H` hazard; row 0 is the top, column 0
//! the left; the cell index is `row * N + col`. Built-in maps ([`GridMap::builtin`]): the paper's
//! 12×12 map, and a 5×5 (2 hazards) and a 20×20 (7 hazards) in the same spirit, each with one
//! road from the left edge to the right edge. See [`GridMap`] for the file format and its errors.
//!
//! # Rewards
//! Entering a cell (staying in place counts as entering it again) gives a reward vector with
//! every component in `[0, 1]`. With `N` the side, `d_road` and `d_haz` the Manhattan distance
//! from the cell to the nearest road and hazard cell, `m = (N − 1)/2`, `row` and `col` 0-based:
//!
//! | objective | name            | reward                         |
//! |-----------|-----------------|--------------------------------|
//! | `o1`      | road            | `max(0, 1 − d_road / (N/2))`   |
//! | `o2`      | hazard          | `min(1, d_haz / ceil(N/3))`    |
//! | `o3`      | right           | `col / (N − 1)`                |
//! | `o4`      | up              | `(N − 1 − row) / (N − 1)`      |
//! | `o5`      | centre row      | `1 − abs(row − m) / m`         |
//! | `o6`      | centre column   | `1 − abs(col − m) / m`         |
//!
//! `N/2` is a real division (2.5 for `N = 5`), `ceil(N/3)` an integer one (2, 4, 7 for
//! `N = 5, 12, 20`). The values are computed in `f64` and stored as `f32`. An environment with
//! `k` objectives uses the first `k`; the paper uses `k ∈ {2, 3, 4, 6}` (3 on the 12×12 map);
//! any `k` in `1..=6` is accepted ([`PAPER_OBJECTIVE_COUNTS`]).
//!
//! # Dynamics
//! Actions 0 up, 1 down, 2 left, 3 right. With probability 0.9 the chosen move happens, else
//! each of the other three with probability 0.1/3; a move off the grid stays in place. Episodes
//! start in a uniformly random cell and are truncated after `3N` steps; there are no terminal
//! states (`terminated` is always false, `truncated` is true on step `3N`). The score of an
//! episode under a specification ψ is the undiscounted sum over its steps of `f(r_t, ψ)`.
//!
//! # Observations
//! [`ObsKind::OneHot`] (`N²` values), [`ObsKind::Coords`] (`[row, col] / (N − 1)`), or
//! [`ObsKind::OneHotCoords`] (both, one-hot first).
//!
//! # Environments
//! [`MoEnv`] is the Gymnasium-like trait; [`NavEnv`] the environment (seeded [`rand_chacha`]
//! stream); [`VecNavEnv`] steps many copies with flat buffers and auto-reset.
//!
//! # MO-Gymnasium environments
//! [`FourRoom`] (`four-room-v0`) and [`ResourceGathering`] (`resource-gathering-v0`) are exact
//! ports of MO-Gymnasium 1.3.2's environments of those names (dynamics, start state, terminal
//! conditions and time limits of 200 and 100 steps), each with its exact [`TabularModel`].
//! Their [`MoEnv`] rewards lie in `[0, 1]`: four-room's already do, resource-gathering's are
//! min–max normalised from its `reward_space` ([`ports::resource_gathering::normalise_reward`]). Their
//! observations are learning-friendly ([`ObsKind`]: one-hot or normalised position, then the
//! item flags); `gym_observation` gives MO-Gymnasium's own. Recorded MO-Gymnasium episodes
//! (`scripts/record_mo_gymnasium.py`) are replayed against them in `tests/mo_gymnasium.rs`.
//!
//! # Oracle
//! [`Oracle`] is the fast oracle of the navigation environments (the generic one over any
//! tabular model is in the next section). It solves the known model exactly: the optimum by
//! backward induction over the `3N` steps (time-dependent policy, uniform start), the
//! uniform-random policy's value, the exact value of any stationary policy, the normalised score
//! `(value − random)/(optimum − random)`, and the infinite-horizon discounted Q-table. [`sample_score`] estimates a policy's score by
//! sampling episodes, as the paper's plots do.
//!
//! ```
//! use morl_env::{GridMap, NavEnv, ObsKind, Oracle};
//! use spec_lang::Spec;
//!
//! let env = NavEnv::new(GridMap::builtin(12)?, 3, ObsKind::OneHot)?;
//! let oracle = Oracle::new(&env);
//! let r = oracle.spec_rewards(&Spec::Obj(3));
//! let best = oracle.optimum(&r);
//! assert_eq!(format!("{:.2} {:.2}", best.value, oracle.random(&r)), "33.88 18.00");
//! # Ok::<(), morl_env::Error>(())
//! ```
//!
//! # Tabular models and the generic oracle
//! Any environment whose exact model is known can implement [`TabularModel`] beside [`MoEnv`]:
//! states `0..n_states()`, a start distribution, per state-action outcomes (next state,
//! probability, terminated) with a reward vector each, and the observation of each state.
//! [`NavEnv`] does (cells, uniform start, the four moves with their slip probabilities).
//! [`TabularOracle::new`] enumerates, breadth-first over all actions, the states reachable from
//! the start within the horizon, validates the model there ([`Error::Model`] names the state
//! and the action) and stores their outcomes in one compact table. For a spec given as a
//! [`spec_lang::CompiledSpec`] it solves the finite-horizon, undiscounted expected episode score
//! from the start distribution: [`TabularOracle::optimum`] (backward induction, time-dependent
//! optimum), [`TabularOracle::random`] (uniform-random policy) and [`TabularOracle::evaluate`]
//! (a stationary policy); a terminated outcome contributes its reward and nothing after it.
//!
//! Policies are asked for their actions only in the states they reach:
//! [`TabularOracle::reach`] runs one breadth-first search under many policies at once and asks
//! for the actions of a whole layer of `(policy, state)` pairs per call (one batched Q-network
//! pass per layer), giving one [`ReachedPolicy`] each. [`TabularOracle::scores`] puts a policy's
//! value between random and optimum ([`Scores`]); [`TabularOracle::sample`] is the sampled
//! measure beside it. Environments without a model get only the sampled measure,
//! [`sample_env_score`], from seeded episodes of the environment itself.
//!
//! ```
//! use morl_env::{GridMap, NavEnv, ObsKind, TabularOracle};
//! use spec_lang::{CompiledSpec, parse};
//!
//! let env = NavEnv::new(GridMap::builtin(12)?, 3, ObsKind::OneHot)?;
//! let oracle = TabularOracle::new(&env)?;
//! assert_eq!(oracle.n_reached(), 144);
//! let spec = CompiledSpec::new(&parse("o3").unwrap());
//! // Always right: one query per breadth-first layer (here one: every cell is a start).
//! let mut right = |pairs: &[(usize, usize)]| vec![3; pairs.len()];
//! let policy = oracle.reach(1, &mut right)?.remove(0);
//! let s = oracle.scores(&spec, &policy);
//! assert_eq!(format!("{:.2} {:.2}", s.optimum, s.random), "33.88 18.00");
//! assert!(s.normalised > 0.9 && s.normalised <= 1.0);
//! # Ok::<(), morl_env::Error>(())
//! ```
//!
//! # Successor features and GPI
//! The distinct reward vectors a world emits form its [`RewardAlphabet`]; a spec's values on
//! them, its [`fingerprint`], make the spec a linear task over the one-hot of the alphabet index.
//! [`DiscountedModel`] solves discounted problems on the reachable states exactly: value
//! iteration for a weight vector, the [`SuccessorFeatures`] of a stationary policy, and the GPI
//! policy of a set of them for any weights, which [`TabularOracle`] then scores. The example
//! `gpi_ceiling` measures a world's exact GPI ceiling over its spec sets.

pub mod error;
pub mod grid;
pub mod mo_env;
pub mod model;
pub mod ports;
pub mod sampled;
pub mod scores;
pub mod successor;
pub mod tabular;
pub mod world;

pub use error::{Error, Result};
pub use grid::actions::{
    DEFAULT_SLIP, DOWN, LEFT, N_ACTIONS, RIGHT, UP, action_arrow, action_name,
};
pub use grid::map::{BUILTIN_SIZES, CellKind, GridMap};
pub use grid::nav::{NavEnv, Step};
pub use grid::oracle::{
    Oracle, Solution, TIE_TOLERANCE, sample_score, sample_scores, sample_scores_time_dependent,
};
pub use grid::rewards::{
    CellRewards, MAX_OBJECTIVES, OBJECTIVE_NAMES, PAPER_OBJECTIVE_COUNTS, RewardTable,
    objective_name, reward_table,
};
pub use grid::vec_env::{VecNavEnv, VecStep, sub_seed};
pub use mo_env::{MoEnv, ObsKind, check_reward};
pub use model::{Outcome, PathStep, TabularModel, likely_path};
pub use ports::four_room::FourRoom;
pub use ports::resource_gathering::ResourceGathering;
pub use sampled::{sample_env_score, sample_env_scores};
pub use scores::{Scores, normalise};
pub use successor::{
    AlphabetFull, DiscountedModel, RewardAlphabet, SuccessorFeatures, Transition, fingerprint,
};
pub use tabular::{PROB_TOLERANCE, ReachedPolicy, Scalarisation, TabularOracle, Weighted};
pub use world::{WORLD_NAMES, World};
