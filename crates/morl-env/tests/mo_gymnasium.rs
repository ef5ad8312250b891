//! Replays episodes recorded from MO-Gymnasium 1.3.2 against the ports `FourRoom` and `ResourceGathering`.
//!
//! The fixtures `tests/fixtures/four_room.json` and `tests/fixtures/resource_gathering.json` (at
//! the repository root) are written by `scripts/record_mo_gymnasium.py`, which CI does not run.
//! Every recorded step must be one of the exact model's outcomes with positive probability
//! (next observation, raw reward, terminated), deterministic steps must be reproduced by
//! `MoEnv::step` itself, and truncation must come on the same step as Gymnasium's TimeLimit.

use morl_env::ports::resource_gathering::{normalise_reward, raw_reward};
use morl_env::{FourRoom, ObsKind, Outcome, ResourceGathering, TabularModel};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    env: String,
    mo_gymnasium: String,
    max_episode_steps: usize,
    episodes: Vec<Episode>,
}

#[derive(Deserialize)]
struct Episode {
    seed: u64,
    start_obs: Vec<i64>,
    steps: Vec<Record>,
}

#[derive(Deserialize)]
struct Record {
    obs: Vec<i64>,
    action: usize,
    reward: Vec<f32>,
    next_obs: Vec<i64>,
    terminated: bool,
    truncated: bool,
}

fn load(name: &str) -> Fixture {
    let path = format!("{}/../../tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// What the replay needs beyond the traits: the inherent methods both ports have.
trait Port: TabularModel {
    fn gym_of(&self, state: usize) -> Vec<i64>;
    fn gym_now(&self) -> Vec<i64>;
    fn state_of_gym(&self, obs: &[i64]) -> Option<usize>;
    fn set(&mut self, state: usize);
    fn last_raw(&self) -> [f32; 3];
    /// Raw MO-Gymnasium reward → the `[0, 1]` reward `MoEnv::step` gives.
    fn normalise(raw: [f32; 3]) -> [f32; 3];
    /// The inverse of `normalise`.
    fn denormalise(normalised: [f32; 3]) -> [f32; 3];
}

/// Implements [`Port`] for a port by the inherent methods of the same names both have, with the
/// port's reward normalisation and its inverse.
macro_rules! port {
    ($env:ty, $normalise:path, $denormalise:path) => {
        impl Port for $env {
            fn gym_of(&self, state: usize) -> Vec<i64> {
                self.gym_observation_of(state)
            }
            fn gym_now(&self) -> Vec<i64> {
                self.gym_observation()
            }
            fn state_of_gym(&self, obs: &[i64]) -> Option<usize> {
                self.state_from_gym_observation(obs)
            }
            fn set(&mut self, state: usize) {
                self.set_state(state)
            }
            fn last_raw(&self) -> [f32; 3] {
                self.last_raw_reward()
            }
            fn normalise(raw: [f32; 3]) -> [f32; 3] {
                $normalise(raw)
            }
            fn denormalise(normalised: [f32; 3]) -> [f32; 3] {
                $denormalise(normalised)
            }
        }
    };
}

// Four-room's rewards are already in `[0, 1]`.
port!(FourRoom, std::convert::identity, std::convert::identity);
port!(ResourceGathering, normalise_reward, raw_reward);

/// Counts of what the replay saw.
#[derive(Default, Debug)]
struct Seen {
    steps: usize,
    stochastic: usize,
    /// Final raw rewards of episodes that terminated.
    terminal_rewards: Vec<[f32; 3]>,
    truncated: usize,
}

fn replay<E: Port>(env: &mut E, fixture: &Fixture, id: &str) -> Seen {
    assert_eq!(fixture.env, id);
    assert_eq!(fixture.mo_gymnasium, "1.3.2");
    assert_eq!(fixture.max_episode_steps, env.horizon());
    let d = env.obs_dim();
    let k = env.n_objectives();
    let (mut obs, mut want, mut reward) = (vec![0.0; d], vec![0.0; d], vec![0.0; k]);
    let (mut outs, mut rews, mut starts) = (Vec::<Outcome>::new(), Vec::new(), Vec::new());
    env.start_distribution(&mut starts);
    let mut seen = Seen::default();
    for (e, ep) in fixture.episodes.iter().enumerate() {
        env.reset(Some(ep.seed), &mut obs);
        let start = env
            .state_of_gym(&ep.start_obs)
            .expect("start observation is a state");
        assert!(
            starts.iter().any(|&(s, p)| s == start && p > 0.0),
            "episode {e}: start {start} has no start probability"
        );
        assert_eq!(env.state(), start, "episode {e}: reset");
        assert_eq!(env.gym_now(), ep.start_obs);
        assert!(!ep.steps.is_empty());
        for (t, rec) in ep.steps.iter().enumerate() {
            let at = format!("{id} episode {e} step {t}");
            let state = env.state_of_gym(&rec.obs).expect("observation is a state");
            assert_eq!(state, env.state(), "{at}: in sync");
            let raw: [f32; 3] = rec.reward.as_slice().try_into().expect("3 rewards");
            let normalised = E::normalise(raw);
            assert_eq!(
                E::denormalise(normalised),
                raw,
                "{at}: normalisation inverts"
            );
            outs.clear();
            rews.clear();
            env.outcomes(state, rec.action, &mut outs, &mut rews);
            let hit = outs.iter().enumerate().find(|&(i, o)| {
                env.gym_of(o.next) == rec.next_obs
                    && o.terminated == rec.terminated
                    && rews[i * k..(i + 1) * k] == normalised
            });
            let (_, o) = hit.unwrap_or_else(|| panic!("{at}: recorded outcome not in the model"));
            assert!(o.prob > 0.0, "{at}: zero probability");
            let (term, trunc) = env.step(rec.action, &mut reward, &mut obs);
            assert_eq!(trunc, rec.truncated, "{at}: truncation");
            assert_eq!(
                trunc,
                t + 1 == env.horizon(),
                "{at}: truncation at the horizon"
            );
            if outs.len() == 1 {
                assert_eq!(env.gym_now(), rec.next_obs, "{at}: step");
                assert_eq!(env.last_raw(), raw, "{at}: raw reward");
                assert_eq!(reward, normalised, "{at}: reward");
                assert_eq!(term, rec.terminated, "{at}: terminated");
                env.observe_state(env.state(), &mut want);
                assert_eq!(obs, want, "{at}: observation");
            } else {
                // A random draw whose stream differs from numpy's: follow the recording.
                seen.stochastic += 1;
                env.set(o.next);
            }
            seen.steps += 1;
        }
        let last = ep.steps.last().unwrap();
        assert!(last.terminated || last.truncated);
        assert!(
            ep.steps[..ep.steps.len() - 1]
                .iter()
                .all(|r| !r.terminated && !r.truncated)
        );
        if last.terminated {
            seen.terminal_rewards
                .push(last.reward.as_slice().try_into().unwrap());
        } else {
            seen.truncated += 1;
        }
    }
    seen
}

#[test]
fn four_room_replays_mo_gymnasium() {
    let fixture = load("four_room.json");
    for kind in [ObsKind::OneHot, ObsKind::Coords] {
        let seen = replay(&mut FourRoom::new(kind), &fixture, "four-room-v0");
        assert_eq!(seen.stochastic, 0);
        assert!(seen.truncated >= 1, "{seen:?}");
        // Reaching the goal: all ones.
        assert!(!seen.terminal_rewards.is_empty(), "{seen:?}");
        assert!(seen.terminal_rewards.iter().all(|r| *r == [1.0; 3]));
    }
}

#[test]
fn resource_gathering_replays_mo_gymnasium() {
    let fixture = load("resource_gathering.json");
    for kind in [ObsKind::OneHot, ObsKind::Coords] {
        let seen = replay(
            &mut ResourceGathering::new(kind),
            &fixture,
            "resource-gathering-v0",
        );
        assert!(seen.stochastic >= 1, "{seen:?}");
        assert!(seen.truncated >= 1, "{seen:?}");
        let ends = &seen.terminal_rewards;
        assert!(ends.iter().any(|r| r[0] == -1.0), "no enemy kill: {seen:?}");
        assert!(
            ends.iter().any(|r| r[1] + r[2] > 0.0),
            "no resource home: {seen:?}"
        );
        assert!(ends.contains(&[0.0; 3]), "no empty return home: {seen:?}");
    }
}
