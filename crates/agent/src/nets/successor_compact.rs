//! The compact form of a successor-feature model that agent files ship: what the agent
//! experienced and chose, from which its features are rebuilt on loading.
//!
//! A learned model's features `ψ` have observations × symbols × actions × policies values (129 MB
//! on 20x20 with 50 policies), but they are determined, up to the learning's remaining TD error,
//! by far less: the counted outcomes of every `(s, a)` (the agent's empirical model of the world)
//! and each policy's greedy action in every state. The compact form keeps those (deflated) and
//! [`decode`] rebuilds every policy's features as the exact evaluation, on the counts, of the
//! policy held at its stored greedy actions `π_k`:
//! `ψ_k(s, a) = Σ_o p̂_o (e(r_o) + γ ψ_k(s'_o, π_k(s'_o)))`, a terminated outcome not
//! bootstrapped, a pair never experienced zero (as in learning). That is the fixed point of the
//! learner's expected TD steps wherever its greedy actions have settled; where they had not, the
//! rebuilt features are those of the policy as it stood when the file was written. The evaluation
//! iterates Gauss-Seidel sweeps in row order, each policy on one thread (so the same bytes give
//! the same features whatever the thread count), until no row's features change by more than
//! [`TOLERANCE`] in L1 norm. The sweeps contract by `γ` in that norm, so every value
//! `ψ_k(s, a) · w` of a spec with values in `[0, 1]` is then within `γ / (1 − γ) · TOLERANCE`
//! (1.9·10⁻⁴ at `γ = 0.95`) of the exact evaluation, plus the `f32` rounding of the sums (about
//! `2^-24 · ‖ψ‖₁ / (1 − γ)`, 2.4·10⁻⁵ there).

use std::io::{Read, Write};

use spec_lang::Spec;

use crate::nets::successor::{
    MAX_ACTIONS, MAX_VALUES, Reader, SeenOutcome, SfModel, put_floats, put_num,
};
use crate::{Error, Result};

/// The magic of [`encode`].
pub const MAGIC: &[u8; 8] = b"MORLSF03";

/// The largest L1 change of a row's features at which the evaluation stops.
pub const TOLERANCE: f32 = 1e-5;

/// The most sweeps of one policy's evaluation (far more than `γ = 0.999` needs); a model that
/// has not converged by then is refused.
const MAX_SWEEPS: usize = 100_000;

/// The largest discount a compact model may have (its evaluation's sweeps grow as `1 / (1 − γ)`).
const MAX_GAMMA: f32 = 0.999;

/// The most bytes a compact model's body may inflate to (a 20x20 model's is under 1 MB).
const MAX_BODY: u64 = 1 << 30;

/// The compact bytes of `m`, learned with discount `gamma`: the header, the policies' specs, the
/// alphabet, the observations met, each policy's greedy action per observation (`u16`) and the
/// counted outcomes, deflated.
///
/// # Errors
/// [`Error::Input`] for no actions or more than 65,536 (a greedy action is stored in 16 bits),
/// or a discount outside `(0, 0.999]`.
pub fn encode(m: &SfModel, gamma: f32) -> Result<Vec<u8>> {
    let (k, a) = (m.n_policies(), m.n_actions());
    if a == 0 || a > MAX_ACTIONS {
        return Err(Error::Input(format!(
            "a compact successor-feature model stores 1 to 65,536 actions, not {a}"
        )));
    }
    if !(gamma > 0.0 && gamma <= MAX_GAMMA) {
        return Err(Error::Input(format!(
            "a compact successor-feature model needs a discount in (0, {MAX_GAMMA}], not {gamma}"
        )));
    }
    let mut body = Vec::new();
    let (put, floats) = (put_num, put_floats);
    for x in [m.n_objectives(), a, m.obs_dim(), m.alphabet().cap(), k] {
        put(&mut body, x);
    }
    body.extend_from_slice(&gamma.to_le_bytes());
    for s in m.policy_specs() {
        let t = s.to_string();
        put(&mut body, t.len());
        body.extend_from_slice(t.as_bytes());
    }
    floats(&mut body, m.alphabet().rows());
    floats(&mut body, m.observations());
    for row in 0..m.n_observations() {
        for q in m.own_q(row).chunks_exact(a) {
            let best = crate::learn::successor::argmax(q) as u16;
            body.extend_from_slice(&best.to_le_bytes());
        }
    }
    for row in 0..m.n_observations() {
        for act in 0..a {
            let (list, _) = m.seen(row, act);
            put(&mut body, list.len());
            for o in list {
                for x in [o.symbol, o.next, o.count] {
                    body.extend_from_slice(&x.to_le_bytes());
                }
            }
        }
    }
    let mut z = flate2::write::DeflateEncoder::new(MAGIC.to_vec(), flate2::Compression::best());
    z.write_all(&body).expect("writing to memory");
    Ok(z.finish().expect("writing to memory"))
}

/// Whether `bytes` are in the compact form.
pub fn is_compact(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC)
}

/// The model of compact bytes: its features rebuilt by exact evaluation of the stored greedy
/// policies on the counted outcomes, its own values `ψ_k · w_k` from them.
///
/// # Errors
/// [`Error::Checkpoint`] if the bytes are not such a model or do not fit together.
pub fn decode(bytes: &[u8]) -> Result<SfModel> {
    let bad = |what: &str| Error::Checkpoint(format!("compact successor-feature model: {what}"));
    if !is_compact(bytes) {
        return Err(bad("bad magic"));
    }
    let mut body = Vec::new();
    flate2::read::DeflateDecoder::new(&bytes[MAGIC.len()..])
        .take(MAX_BODY + 1)
        .read_to_end(&mut body)
        .map_err(|e| bad(&format!("cannot inflate: {e}")))?;
    if body.len() as u64 > MAX_BODY {
        return Err(bad(&format!("inflates to more than {MAX_BODY} bytes")));
    }
    let mut r = Reader::new(&body);
    let t = || bad("truncated");
    let mut head = [0usize; 5];
    for h in &mut head {
        *h = r.num().ok_or_else(t)?;
    }
    let [n_obj, n_act, obs_dim, cap, n_pol] = head;
    if n_act == 0 || n_act > MAX_ACTIONS || n_obj == 0 || obs_dim == 0 {
        return Err(bad(
            "no actions, objectives or observation values, or too many actions",
        ));
    }
    let gamma = f32::from_le_bytes(r.take(4).ok_or_else(t)?.try_into().expect("4 bytes"));
    if !(gamma > 0.0 && gamma <= MAX_GAMMA) {
        return Err(bad(&format!("discount {gamma} is not in (0, {MAX_GAMMA}]")));
    }
    let mut specs: Vec<Spec> = Vec::with_capacity(n_pol.min(1 << 16));
    for _ in 0..n_pol {
        let len = r.num().ok_or_else(t)?;
        let text = std::str::from_utf8(r.take(len).ok_or_else(t)?)
            .map_err(|_| bad("a policy spec is not UTF-8"))?;
        specs.push(spec_lang::parse(text).map_err(|e| bad(&format!("policy spec: {e}")))?);
    }
    let mut m =
        SfModel::new(n_obj, n_act, obs_dim, &specs, cap).map_err(|e| bad(&e.to_string()))?;
    let alphabet = r.floats().ok_or_else(t)?;
    if !alphabet.len().is_multiple_of(n_obj) {
        return Err(bad("the alphabet's vectors do not fit the objectives"));
    }
    for v in alphabet.chunks_exact(n_obj) {
        m.symbol(v).map_err(|e| bad(&e.to_string()))?;
    }
    if m.alphabet().len() != alphabet.len() / n_obj {
        return Err(bad("a reward vector is stored twice"));
    }
    let obs = r.floats().ok_or_else(t)?;
    if !obs.len().is_multiple_of(obs_dim) {
        return Err(bad("observation rows do not fit the observation length"));
    }
    let values = (obs.len() / obs_dim)
        .checked_mul(m.alphabet().len().max(1))
        .and_then(|x| x.checked_mul(n_act))
        .and_then(|x| x.checked_mul(n_pol))
        .filter(|&x| x <= MAX_VALUES)
        .ok_or_else(|| bad(&format!("more than {MAX_VALUES} feature values")))?;
    debug_assert!(values <= MAX_VALUES);
    // Per row: a greedy action (2 bytes) per policy and an outcome list (its 8-byte length at
    // least) per action, refused before the rows are allocated if the bytes cannot hold them.
    let rows = obs.len() / obs_dim;
    let need = n_pol
        .checked_mul(2)
        .and_then(|x| x.checked_add(n_act.checked_mul(8)?))
        .and_then(|x| x.checked_mul(rows));
    if need.is_none_or(|x| x > r.remaining()) {
        return Err(t());
    }
    for o in obs.chunks_exact(obs_dim) {
        m.row_or_insert(o);
    }
    let (n, d) = (m.n_observations(), m.alphabet().len());
    if n != obs.len() / obs_dim {
        return Err(bad("an observation is stored twice"));
    }
    if r.remaining() / 2 < n * n_pol {
        return Err(t());
    }
    let mut greedy = vec![0usize; n * n_pol];
    for g in &mut greedy {
        let b = r.take(2).ok_or_else(t)?;
        *g = usize::from(u16::from_le_bytes(b.try_into().expect("2 bytes")));
        if *g >= n_act {
            return Err(bad("a greedy action beyond the actions"));
        }
    }
    let mut outcomes: Vec<Vec<SeenOutcome>> = Vec::with_capacity(n * n_act);
    for _ in 0..n * n_act {
        let len = r.num().ok_or_else(t)?;
        let mut list = Vec::with_capacity(len.min(r.remaining() / 12));
        for _ in 0..len {
            let mut x = [0u32; 3];
            for v in &mut x {
                *v = u32::from_le_bytes(r.take(4).ok_or_else(t)?.try_into().expect("4 bytes"));
            }
            let [symbol, next, count] = x;
            let fits = (symbol as usize) < d
                && ((next as usize) < n || next == SeenOutcome::END)
                && count > 0;
            if !fits {
                return Err(bad("an outcome does not fit the alphabet or the rows"));
            }
            list.push(SeenOutcome {
                symbol,
                next,
                count,
            });
        }
        if list.iter().map(|o| u64::from(o.count)).sum::<u64>() > u64::from(u32::MAX) {
            return Err(bad("an action's counts sum beyond 32 bits"));
        }
        outcomes.push(list);
    }
    if r.remaining() != 0 {
        return Err(bad("trailing bytes"));
    }
    m.set_outcomes(outcomes);
    let psi = evaluate(&m, &greedy, gamma).ok_or_else(|| {
        bad(&format!(
            "the features did not converge in {MAX_SWEEPS} sweeps"
        ))
    })?;
    m.set_features(psi);
    Ok(m)
}

/// Every policy's features `[N][d × A × K]` (the model's layout) by exact evaluation of its
/// greedy actions `greedy[s × K + k]` on the model's counted outcomes. The policies are
/// evaluated on the machine's threads (each alone, so the result does not depend on how many).
/// `None` if a policy's evaluation does not converge in [`MAX_SWEEPS`].
fn evaluate(m: &SfModel, greedy: &[usize], gamma: f32) -> Option<Vec<Vec<f32>>> {
    let (n, d, k, a) = (
        m.n_observations(),
        m.alphabet().len(),
        m.n_policies(),
        m.n_actions(),
    );
    let threads = std::thread::available_parallelism()
        .map_or(1, usize::from)
        .clamp(1, k.max(1));
    let mut psi = vec![vec![0f32; d * a * k]; n];
    let mut new = vec![0f32; d];
    let mut converged = true;
    std::thread::scope(|scope| {
        let (send, receive) = std::sync::mpsc::channel();
        for t in 0..threads {
            let send = send.clone();
            scope.spawn(move || {
                for p in (t..k).step_by(threads) {
                    let x = state_features(m, |s| greedy[s * k + p], gamma);
                    let failed = x.is_none();
                    if send.send((p, x)).is_err() || failed {
                        return;
                    }
                }
            });
        }
        drop(send);
        // Each policy's features at every action: one backup from its state features.
        for (p, x) in receive {
            let Some(x) = x else {
                converged = false;
                break;
            };
            for (s, features) in psi.iter_mut().enumerate() {
                for act in 0..a {
                    backup(m, gamma, &x, s, act, &mut new);
                    for (j, &v) in new.iter().enumerate() {
                        features[j * a * k + act * k + p] = v;
                    }
                }
            }
        }
    });
    converged.then_some(psi)
}

/// One policy's state features `x[s] = ψ(s, π(s))`, `[N × d]`: Gauss-Seidel sweeps of
/// [`backup`] in row order from zero, until no row changes by more than [`TOLERANCE`] (L1);
/// `None` if that takes more than [`MAX_SWEEPS`].
fn state_features(m: &SfModel, policy: impl Fn(usize) -> usize, gamma: f32) -> Option<Vec<f32>> {
    let (n, d) = (m.n_observations(), m.alphabet().len());
    let mut x = vec![0f32; n * d];
    let mut new = vec![0f32; d];
    for _ in 0..MAX_SWEEPS {
        let mut change = 0f32;
        for s in 0..n {
            backup(m, gamma, &x, s, policy(s), &mut new);
            let row = &mut x[s * d..(s + 1) * d];
            change = change.max(l1_distance(row, &new));
            row.copy_from_slice(&new);
        }
        if change <= TOLERANCE {
            return Some(x);
        }
    }
    None
}

/// The expected features of `(row, act)`'s counted outcomes under the state features `x`:
/// `Σ_o p̂_o (e(r_o) + γ x[s'_o])`, nothing bootstrapped after a termination; zero if never
/// experienced.
fn backup(m: &SfModel, gamma: f32, x: &[f32], row: usize, act: usize, out: &mut [f32]) {
    let d = out.len();
    out.fill(0.0);
    let (list, total) = m.seen(row, act);
    for o in list {
        let p = o.count as f32 / total as f32;
        out[o.symbol as usize] += p;
        if o.next != SeenOutcome::END {
            let g = gamma * p;
            let next = &x[o.next as usize * d..(o.next as usize + 1) * d];
            for (v, &xn) in out.iter_mut().zip(next) {
                *v += g * xn;
            }
        }
    }
}

/// `Σ |a_i − b_i|`, in eight lanes (a fixed order, so the same on every machine) that the
/// compiler vectorises: a one-accumulator sum waits on each addition in turn.
fn l1_distance(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| (x - y).abs())
        .sum();
    for (x, y) in ca.zip(cb) {
        for ((l, &x), &y) in lanes.iter_mut().zip(x).zip(y) {
            *l += (x - y).abs();
        }
    }
    lanes.iter().sum::<f32>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(s: &str) -> Spec {
        spec_lang::parse(s).unwrap()
    }

    /// One observation; action 0 stays (reward `[1, 0]`), action 1 ends (reward `[0, 1]`).
    /// Policy `o1` stays for good, policy `o2` ends at once.
    fn loop_world() -> SfModel {
        let mut m = SfModel::new(2, 2, 1, &[spec("o1"), spec("o2")], 8).unwrap();
        for _ in 0..3 {
            m.experience(&[0.0], 0, &[1.0, 0.0], &[0.0], false).unwrap();
        }
        m.experience(&[0.0], 1, &[0.0, 1.0], &[0.0], true).unwrap();
        // Own values `[K × A]` that make policy 0 pick action 0 and policy 1 action 1.
        let (_, q) = m.row_mut(0);
        q.copy_from_slice(&[5.0, 0.0, 0.0, 1.0]);
        m
    }

    #[test]
    fn features_are_the_exact_evaluation_of_the_stored_policies() {
        let back = decode(&encode(&loop_world(), 0.95).unwrap()).unwrap();
        // `[symbol][action][policy]`.
        let psi = back.psi(0);
        let at = |j: usize, a: usize, k: usize| psi[j * 4 + a * 2 + k];
        let want = [
            // ψ_0(s, 0) = e0 / (1 − γ); ψ_0(s, 1) = e1.
            ((0, 0, 0), 20.0),
            ((1, 0, 0), 0.0),
            ((0, 1, 0), 0.0),
            ((1, 1, 0), 1.0),
            // ψ_1(s, 0) = e0 + γ ψ_1(s, 1) = e0 + γ e1; ψ_1(s, 1) = e1.
            ((0, 0, 1), 1.0),
            ((1, 0, 1), 0.95),
            ((0, 1, 1), 0.0),
            ((1, 1, 1), 1.0),
        ];
        for ((j, a, k), v) in want {
            let got = at(j, a, k);
            assert!(
                (got - v).abs() <= 2e-4,
                "ψ_{k}(s, {a})[{j}] = {got}, not {v}"
            );
        }
        // Own values are ψ · w: policy `o1` values symbol 0, `o2` symbol 1.
        let q = back.own_q(0);
        for (got, want) in q
            .iter()
            .zip([at(0, 0, 0), at(0, 1, 0), at(1, 0, 1), at(1, 1, 1)])
        {
            assert!((got - want).abs() < 1e-6);
        }
        assert_eq!(back.seen(0, 0).1, 3);
        assert_eq!(back.policy_specs(), loop_world().policy_specs());
    }

    #[test]
    fn the_same_bytes_give_the_same_model_and_bad_bytes_an_error() {
        let bytes = encode(&loop_world(), 0.95).unwrap();
        assert_eq!(
            decode(&bytes).unwrap().to_bytes(),
            decode(&bytes).unwrap().to_bytes()
        );
        assert!(is_compact(&bytes) && !is_compact(&loop_world().to_bytes()));
        for cut in [4, 12, bytes.len() - 1] {
            let e = decode(&bytes[..cut]).unwrap_err().to_string();
            assert!(e.contains("compact successor-feature model"), "{e}");
        }
        let mut flipped = bytes.clone();
        let last = flipped.len() - 3;
        flipped[last] ^= 0xff;
        assert!(decode(&flipped).is_err());
    }
}
