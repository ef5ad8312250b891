//! Quantitative semantics (the paper's, exactly; all arithmetic in `f32`):
//!
//! | spec | value |
//! |---|---|
//! | `oN` | `r[N-1]` |
//! | `!oN` | `1 - r[N-1]` |
//! | `oN >= c` | `1` if `r[N-1] >= c` else `0` |
//! | `oN <= c` | `1` if `r[N-1] <= c` else `0` |
//! | `a & b` | `min(a, b)` |
//! | `a \| b` | `max(a, b)` |
//!
//! For rewards in [0, 1] every value is in [0, 1]. [`eval`] walks the tree; [`CompiledSpec`] is a
//! flat postfix program for the hot loops ([`CompiledSpec::eval_batch`], [`eval_many`]).
//!
//! All evaluators index the reward vector by objective and panic if a vector is shorter than
//! the spec's highest objective (a programming error; [`crate::parse_for`] rules it out).

use crate::ast::Spec;

#[inline(always)]
fn fmin(a: f32, b: f32) -> f32 {
    if b < a { b } else { a }
}

#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if b > a { b } else { a }
}

#[inline(always)]
fn step(b: bool) -> f32 {
    if b { 1.0 } else { 0.0 }
}

/// The value of `spec` on the reward vector `r` (`r[n - 1]` is objective `n`).
///
/// # Panics
/// If `r` is shorter than the highest objective of `spec` (or the spec mentions `o0`).
pub fn eval(spec: &Spec, r: &[f32]) -> f32 {
    match spec {
        Spec::Obj(n) => r[n - 1],
        Spec::NotObj(n) => 1.0 - r[n - 1],
        Spec::Ge(n, c) => step(r[n - 1] >= *c),
        Spec::Le(n, c) => step(r[n - 1] <= *c),
        Spec::And(a, b) => fmin(eval(a, r), eval(b, r)),
        Spec::Or(a, b) => fmax(eval(a, r), eval(b, r)),
    }
}

impl Spec {
    /// The value of this spec on `r`; see [`eval`].
    pub fn eval(&self, r: &[f32]) -> f32 {
        eval(self, r)
    }

    /// The highest objective number in the spec (1-based).
    pub fn max_objective(&self) -> usize {
        match self {
            Spec::Obj(n) | Spec::NotObj(n) | Spec::Ge(n, _) | Spec::Le(n, _) => *n,
            Spec::And(a, b) | Spec::Or(a, b) => a.max_objective().max(b.max_objective()),
        }
    }

    /// The number of atomic predicates (leaves).
    pub fn n_atoms(&self) -> usize {
        match self {
            Spec::And(a, b) | Spec::Or(a, b) => a.n_atoms() + b.n_atoms(),
            _ => 1,
        }
    }

    /// The depth of the tree (an atom has depth 1).
    pub fn depth(&self) -> usize {
        match self {
            Spec::And(a, b) | Spec::Or(a, b) => 1 + a.depth().max(b.depth()),
            _ => 1,
        }
    }

    /// Whether this is an atomic predicate (not `And`/`Or`).
    pub fn is_atom(&self) -> bool {
        !matches!(self, Spec::And(..) | Spec::Or(..))
    }
}

/// An atomic predicate with a 0-based objective index.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Leaf {
    Obj(usize),
    NotObj(usize),
    Ge(usize, f32),
    Le(usize, f32),
}

impl Leaf {
    fn of(spec: &Spec) -> Option<Leaf> {
        Some(match *spec {
            Spec::Obj(n) => Leaf::Obj(n.wrapping_sub(1)),
            Spec::NotObj(n) => Leaf::NotObj(n.wrapping_sub(1)),
            Spec::Ge(n, c) => Leaf::Ge(n.wrapping_sub(1), c),
            Spec::Le(n, c) => Leaf::Le(n.wrapping_sub(1), c),
            _ => return None,
        })
    }

    fn obj(self) -> usize {
        match self {
            Leaf::Obj(i) | Leaf::NotObj(i) | Leaf::Ge(i, _) | Leaf::Le(i, _) => i,
        }
    }

    #[inline(always)]
    fn value(self, r: &[f32]) -> f32 {
        match self {
            Leaf::Obj(i) => r[i],
            Leaf::NotObj(i) => 1.0 - r[i],
            Leaf::Ge(i, c) => step(r[i] >= c),
            Leaf::Le(i, c) => step(r[i] <= c),
        }
    }
}

/// One instruction of the postfix program.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Instr {
    /// Push a leaf's value.
    Push(Leaf),
    /// top = min(top, leaf).
    MinLeaf(Leaf),
    /// top = max(top, leaf).
    MaxLeaf(Leaf),
    /// Pop b, a; push min(a, b).
    Min,
    /// Pop b, a; push max(a, b).
    Max,
}

/// Vectors evaluated together by the batched evaluators.
const LANES: usize = 64;
/// Stack depth of the on-stack buffers of [`CompiledSpec::eval_batch`].
const BATCH_STACK: usize = 8;
/// Objectives of the on-stack column buffer of [`CompiledSpec::eval_batch`].
const BATCH_OBJ: usize = 16;
/// Stack depth of the scalar evaluator: a program's stack need is at most log2(atoms) + 1.
const SCALAR_STACK: usize = 66;

/// A spec compiled to a flat postfix program over a value stack.
///
/// Compilation orders the operands of `&`/`|` (which commute exactly: min and max) so that the
/// deeper operand is evaluated first (Sethi–Ullman), and fuses an operator with an atomic
/// operand into one instruction. The stack then needs at most log2(atoms) + 1 slots, which fit
/// in fixed-size buffers: evaluation never allocates (except [`eval_many`]'s output and one
/// transposed copy of the rewards).
#[derive(Clone, Debug, PartialEq)]
pub struct CompiledSpec {
    prog: Vec<Instr>,
    stack_need: usize,
    max_obj: usize,
}

impl CompiledSpec {
    /// Compiles `spec`.
    pub fn new(spec: &Spec) -> CompiledSpec {
        let mut prog = Vec::new();
        let stack_need = compile(spec, &mut prog);
        CompiledSpec {
            prog,
            stack_need,
            max_obj: spec.max_objective(),
        }
    }

    /// The highest objective number the spec reads (1-based); reward vectors need at least this
    /// many entries.
    pub fn max_objective(&self) -> usize {
        self.max_obj
    }

    /// The value on one reward vector `r` (same result as [`eval`]).
    ///
    /// # Panics
    /// If `r.len() < self.max_objective()`.
    pub fn eval(&self, r: &[f32]) -> f32 {
        assert!(
            r.len() >= self.max_obj,
            "reward vector has {} entries, the spec reads o{}",
            r.len(),
            self.max_obj
        );
        let mut stack = [0f32; SCALAR_STACK];
        let mut sp = 0;
        for ins in &self.prog {
            match *ins {
                Instr::Push(l) => {
                    stack[sp] = l.value(r);
                    sp += 1;
                }
                Instr::MinLeaf(l) => stack[sp - 1] = fmin(stack[sp - 1], l.value(r)),
                Instr::MaxLeaf(l) => stack[sp - 1] = fmax(stack[sp - 1], l.value(r)),
                Instr::Min => {
                    sp -= 1;
                    stack[sp - 1] = fmin(stack[sp - 1], stack[sp]);
                }
                Instr::Max => {
                    sp -= 1;
                    stack[sp - 1] = fmax(stack[sp - 1], stack[sp]);
                }
            }
        }
        stack[0]
    }

    /// Evaluates the spec on every row of `rewards` (row-major `[n_vectors × n_obj]`), writing
    /// `out[v]` for vector `v`. Does not allocate.
    ///
    /// # Panics
    /// If `n_obj` is 0 or below `self.max_objective()`, if `rewards.len()` is not a multiple of
    /// `n_obj`, or if `out.len() != rewards.len() / n_obj`.
    pub fn eval_batch(&self, rewards: &[f32], n_obj: usize, out: &mut [f32]) {
        check_shape(self.max_obj, rewards, n_obj);
        assert_eq!(
            out.len(),
            rewards.len() / n_obj,
            "out must have one entry per reward vector"
        );
        if self.stack_need > BATCH_STACK || self.max_obj > BATCH_OBJ {
            for (o, r) in out.iter_mut().zip(rewards.chunks_exact(n_obj)) {
                *o = self.eval(r);
            }
            return;
        }
        let mut cols = [[0f32; LANES]; BATCH_OBJ];
        let mut stack = [[0f32; LANES]; BATCH_STACK];
        for (rows, out) in rewards.chunks(LANES * n_obj).zip(out.chunks_mut(LANES)) {
            let n = out.len();
            for (v, r) in rows.chunks_exact(n_obj).enumerate() {
                for (i, col) in cols.iter_mut().enumerate().take(self.max_obj) {
                    col[v] = r[i];
                }
            }
            self.run(&mut stack, n, |i| &cols[i][..n]);
            out.copy_from_slice(&stack[0][..n]);
        }
    }

    /// Runs the program on `n <= LANES` vectors given column-wise: `col(i)` holds objective
    /// `i`'s (0-based) values, at least `n` of them. The result is in `stack[0][..n]`.
    #[inline(always)]
    fn run<'a>(&self, stack: &mut [[f32; LANES]], n: usize, col: impl Fn(usize) -> &'a [f32]) {
        let mut sp = 0;
        for ins in &self.prog {
            match *ins {
                Instr::Push(l) => {
                    let src = &col(l.obj())[..n];
                    let dst = &mut stack[sp][..n];
                    match l {
                        Leaf::Obj(_) => dst.copy_from_slice(src),
                        Leaf::NotObj(_) => dst.iter_mut().zip(src).for_each(|(d, &x)| *d = 1.0 - x),
                        Leaf::Ge(_, c) => dst
                            .iter_mut()
                            .zip(src)
                            .for_each(|(d, &x)| *d = step(x >= c)),
                        Leaf::Le(_, c) => dst
                            .iter_mut()
                            .zip(src)
                            .for_each(|(d, &x)| *d = step(x <= c)),
                    }
                    sp += 1;
                }
                Instr::MinLeaf(l) => {
                    let src = &col(l.obj())[..n];
                    let dst = &mut stack[sp - 1][..n];
                    match l {
                        Leaf::Obj(_) => {
                            dst.iter_mut().zip(src).for_each(|(d, &x)| *d = fmin(*d, x))
                        }
                        Leaf::NotObj(_) => dst
                            .iter_mut()
                            .zip(src)
                            .for_each(|(d, &x)| *d = fmin(*d, 1.0 - x)),
                        Leaf::Ge(_, c) => dst
                            .iter_mut()
                            .zip(src)
                            .for_each(|(d, &x)| *d = fmin(*d, step(x >= c))),
                        Leaf::Le(_, c) => dst
                            .iter_mut()
                            .zip(src)
                            .for_each(|(d, &x)| *d = fmin(*d, step(x <= c))),
                    }
                }
                Instr::MaxLeaf(l) => {
                    let src = &col(l.obj())[..n];
                    let dst = &mut stack[sp - 1][..n];
                    match l {
                        Leaf::Obj(_) => {
                            dst.iter_mut().zip(src).for_each(|(d, &x)| *d = fmax(*d, x))
                        }
                        Leaf::NotObj(_) => dst
                            .iter_mut()
                            .zip(src)
                            .for_each(|(d, &x)| *d = fmax(*d, 1.0 - x)),
                        Leaf::Ge(_, c) => dst
                            .iter_mut()
                            .zip(src)
                            .for_each(|(d, &x)| *d = fmax(*d, step(x >= c))),
                        Leaf::Le(_, c) => dst
                            .iter_mut()
                            .zip(src)
                            .for_each(|(d, &x)| *d = fmax(*d, step(x <= c))),
                    }
                }
                Instr::Min | Instr::Max => {
                    sp -= 1;
                    let (lo, hi) = stack.split_at_mut(sp);
                    let (dst, src) = (&mut lo[sp - 1][..n], &hi[0][..n]);
                    if *ins == Instr::Min {
                        dst.iter_mut().zip(src).for_each(|(d, &x)| *d = fmin(*d, x));
                    } else {
                        dst.iter_mut().zip(src).for_each(|(d, &x)| *d = fmax(*d, x));
                    }
                }
            }
        }
    }
}

impl From<&Spec> for CompiledSpec {
    fn from(spec: &Spec) -> Self {
        CompiledSpec::new(spec)
    }
}

fn check_shape(max_obj: usize, rewards: &[f32], n_obj: usize) {
    assert!(n_obj > 0, "n_obj must be positive");
    assert!(
        n_obj >= max_obj,
        "the spec reads o{max_obj} but reward vectors have {n_obj} entries"
    );
    assert_eq!(
        rewards.len() % n_obj,
        0,
        "rewards.len() must be a multiple of n_obj"
    );
}

/// Emits the program of `spec`; returns its stack need.
fn compile(spec: &Spec, prog: &mut Vec<Instr>) -> usize {
    let (a, b, and) = match spec {
        Spec::And(a, b) => (a, b, true),
        Spec::Or(a, b) => (a, b, false),
        leaf => {
            prog.push(Instr::Push(Leaf::of(leaf).expect("atom")));
            return 1;
        }
    };
    let fused = |l: Leaf| {
        if and {
            Instr::MinLeaf(l)
        } else {
            Instr::MaxLeaf(l)
        }
    };
    match (Leaf::of(a), Leaf::of(b)) {
        (_, Some(lb)) => {
            let need = compile(a, prog);
            prog.push(fused(lb));
            need
        }
        (Some(la), None) => {
            let need = compile(b, prog);
            prog.push(fused(la));
            need
        }
        (None, None) => {
            let (na, nb) = (need(a), need(b));
            let (first, second) = if na >= nb { (a, b) } else { (b, a) };
            compile(first, prog);
            compile(second, prog);
            prog.push(if and { Instr::Min } else { Instr::Max });
            if na == nb { na + 1 } else { na.max(nb) }
        }
    }
}

/// The stack need of `spec`'s program (as [`compile`] returns it).
fn need(spec: &Spec) -> usize {
    match spec {
        Spec::And(a, b) | Spec::Or(a, b) => match (a.is_atom(), b.is_atom()) {
            (true, true) => 1,
            (false, true) => need(a),
            (true, false) => need(b),
            (false, false) => {
                let (na, nb) = (need(a), need(b));
                if na == nb { na + 1 } else { na.max(nb) }
            }
        },
        _ => 1,
    }
}

/// Evaluates every spec on every reward vector: `rewards` is row-major `[n_vectors × n_obj]`,
/// the result row-major `[n_specs × n_vectors]` (`out[s * n_vectors + v]`).
///
/// # Panics
/// As [`CompiledSpec::eval_batch`], for any spec.
pub fn eval_many(specs: &[CompiledSpec], rewards: &[f32], n_obj: usize) -> Vec<f32> {
    let max_obj = specs.iter().map(|s| s.max_obj).max().unwrap_or(0);
    check_shape(max_obj, rewards, n_obj);
    let n_vec = rewards.len() / n_obj;
    let mut out = vec![0f32; specs.len() * n_vec];
    if n_vec == 0 {
        return out;
    }
    // Column-major copy, so that every leaf reads a contiguous slice.
    let mut cols = vec![0f32; rewards.len()];
    for (v, r) in rewards.chunks_exact(n_obj).enumerate() {
        for (i, &x) in r.iter().enumerate() {
            cols[i * n_vec + v] = x;
        }
    }
    let depth = specs.iter().map(|s| s.stack_need).max().unwrap_or(1);
    let mut stack = vec![[0f32; LANES]; depth];
    // Spec by spec, so the output is written sequentially (the rewards stay in cache).
    for (spec, row) in specs.iter().zip(out.chunks_mut(n_vec)) {
        for (k, out) in row.chunks_mut(LANES).enumerate() {
            let (base, n) = (k * LANES, out.len());
            spec.run(&mut stack, n, |i| {
                &cols[i * n_vec + base..i * n_vec + base + n]
            });
            out.copy_from_slice(&stack[0][..n]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse;

    #[test]
    fn paper_semantics() {
        let r = [0.2, 0.9, 1.0];
        let v = |s: &str| eval(&parse(s).unwrap(), &r);
        assert_eq!(v("o1"), 0.2);
        assert_eq!(v("!o1"), 1.0 - 0.2f32);
        assert_eq!(v("o1 >= .2"), 1.0);
        assert_eq!(v("o1 >= .3"), 0.0);
        assert_eq!(v("o1 <= .2"), 1.0);
        assert_eq!(v("o1 <= .1"), 0.0);
        assert_eq!(v("o1 & o2"), 0.2);
        assert_eq!(v("o1 | o2"), 0.9);
        assert_eq!(v("o2 & (o1 | o3)"), 0.9);
        assert_eq!(v("o1 >= .5 & o2"), 0.0);
        assert_eq!(v("o1 & !o2"), 0.2f32.min(1.0 - 0.9));
    }

    #[test]
    fn compiled_agrees_with_tree() {
        let specs = [
            "o1",
            "!o2 & o3 >= .5",
            "(o1 | o2) & (o3 | !o1) | (o2 & o3 <= .3) & (o1 | o2 & (o3 | o1))",
            "o1 & (o2 & (o3 & (o1 | o2)))",
        ];
        let rewards: Vec<f32> = (0..300).map(|i| ((i * 37) % 101) as f32 / 100.0).collect();
        let compiled: Vec<_> = specs
            .iter()
            .map(|s| CompiledSpec::new(&parse(s).unwrap()))
            .collect();
        let many = eval_many(&compiled, &rewards, 3);
        for (k, src) in specs.iter().enumerate() {
            let spec = parse(src).unwrap();
            let c = &compiled[k];
            assert_eq!(c.max_objective(), 3.min(spec.max_objective()));
            let mut out = vec![0.0; 100];
            c.eval_batch(&rewards, 3, &mut out);
            for (v, r) in rewards.chunks(3).enumerate() {
                let want = eval(&spec, r);
                assert_eq!(c.eval(r), want);
                assert_eq!(out[v], want);
                assert_eq!(many[k * 100 + v], want);
            }
        }
    }

    #[test]
    fn stack_need_is_logarithmic() {
        // A balanced tree of 64 atoms needs log2(64) + 1 = 7 slots minus the fused last level.
        fn balanced(k: u32) -> Spec {
            if k == 0 {
                Spec::Obj(1)
            } else {
                Spec::And(Box::new(balanced(k - 1)), Box::new(balanced(k - 1)))
            }
        }
        let c = CompiledSpec::new(&balanced(6));
        assert_eq!(c.stack_need, 6);
        let chain = parse(&vec!["o1"; 500].join(" & ")).unwrap();
        assert_eq!(CompiledSpec::new(&chain).stack_need, 1);
    }
}
