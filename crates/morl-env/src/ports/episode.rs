//! What both MO-Gymnasium ports do alike around their own rules ([`Port`]): an episode's
//! bookkeeping ([`Episode`]) and the [`crate::MoEnv`] reset and step that run it ([`reset`],
//! [`step`]).

use crate::model::TabularModel;

/// The number of objectives of both ports (the length of their reward vectors).
pub(crate) const N_OBJECTIVES: usize = 3;

/// Where a port's episode stands.
#[derive(Clone, Debug)]
pub(crate) struct Episode {
    /// The start state of every episode.
    start: usize,
    /// The current state.
    pub(crate) state: usize,
    /// The steps taken since the last reset.
    pub(crate) t: usize,
    /// Whether the port has been reset (a new one is reset by its first step).
    started: bool,
    /// The raw MO-Gymnasium reward of the last step (zeros after a reset).
    pub(crate) last_raw: [f32; N_OBJECTIVES],
}

impl Episode {
    /// The episodes of a port that starts in `start`, not yet reset.
    pub(crate) fn new(start: usize) -> Episode {
        Episode {
            start,
            state: start,
            t: 0,
            started: false,
            last_raw: [0.0; N_OBJECTIVES],
        }
    }

    /// Starts a new episode; returns its start state.
    fn restart(&mut self) -> usize {
        self.state = self.start;
        self.t = 0;
        self.started = true;
        self.last_raw = [0.0; N_OBJECTIVES];
        self.start
    }

    /// Puts the port into `state` of its `n_states`, leaving the step count as it is.
    ///
    /// # Panics
    /// If `state >= n_states`.
    pub(crate) fn set_state(&mut self, state: usize, n_states: usize) {
        assert!(state < n_states, "state {state} out of range");
        self.state = state;
        self.started = true;
    }

    /// Records a step to `next` with raw reward `raw`; returns the step count.
    fn advance(&mut self, next: usize, raw: [f32; N_OBJECTIVES]) -> usize {
        self.state = next;
        self.t += 1;
        self.last_raw = raw;
        self.t
    }
}

/// A port's own rules, which [`step`] runs.
pub(crate) trait Port: TabularModel {
    /// One step of `action` from the current state, `(next state, raw reward, terminated)`,
    /// drawn from the port's random stream where its rules are random.
    fn draw(&mut self, action: usize) -> (usize, [f32; N_OBJECTIVES], bool);
    /// The reward [`crate::MoEnv::step`] gives for a raw one (in `[0, 1]`).
    fn reward_of(raw: [f32; N_OBJECTIVES]) -> [f32; N_OBJECTIVES];
    /// The episode.
    fn episode(&mut self) -> &mut Episode;
}

/// A port's [`crate::MoEnv::reset`] after any reseeding: a new episode in the start state, whose
/// observation is written into `obs`.
pub(crate) fn reset<P: Port>(port: &mut P, obs: &mut [f32]) {
    let start = port.episode().restart();
    port.observe_state(start, obs);
}

/// A port's [`crate::MoEnv::step`]: a port never reset is reset first with `reset(None)`; then
/// the step is drawn and recorded, its reward and the next observation written, and every step
/// from the horizon-th on reports `truncated`.
pub(crate) fn step<P: Port>(
    port: &mut P,
    action: usize,
    reward: &mut [f32],
    obs: &mut [f32],
) -> (bool, bool) {
    if !port.episode().started {
        let mut first = vec![0.0; port.obs_dim()];
        port.reset(None, &mut first);
    }
    let (next, raw, terminated) = port.draw(action);
    let truncated = port.episode().advance(next, raw) >= port.horizon();
    reward[..N_OBJECTIVES].copy_from_slice(&P::reward_of(raw));
    port.observe_state(next, obs);
    (terminated, truncated)
}
