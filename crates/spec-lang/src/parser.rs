//! The parser: an operator-precedence (Pratt-style) parser driven by explicit stacks, so that
//! deeply nested input cannot overflow the call stack.
//!
//! Precedence: `&` binds tighter than `|`; both are left-associative, so `a | b & c` is
//! `a | (b & c)` and `a & b & c` is `(a & b) & c`. Atoms are `oN`, `!oN`, `oN >= c`, `oN <= c`.
//!
//! Errors: value problems (`o0`, objectives beyond `n_objectives`, constants outside [0, 1]) are
//! all collected; a structural problem stops parsing at the first one. Lexical errors are all
//! reported (up to [`crate::lexer::MAX_LEX_DIAGNOSTICS`]) and stop parsing.
//! The resulting tree may hold at most [`MAX_DEPTH`] operators on any path from its root to an
//! atom (parentheses alone do not count: `((((o1))))` is an atom), so that the recursive `Drop`,
//! `Clone` and `Debug` of [`Spec`] stay safe on any thread. A flat chain `o1 & o1 & …` counts
//! every operator (left associativity), so 1000 operators (1001 terms) is its limit too.

use std::ops::Range;

use crate::ast::Spec;
use crate::error::{Diagnostic, Error, Result};
use crate::lexer::{Token, TokenKind, lex};

/// The most operators on one root-to-atom path of a parsed tree (a chain `o1 & o1 & …` of 1000
/// operators, 1001 terms, is the longest accepted).
pub const MAX_DEPTH: usize = 1000;

/// Parses a specification (any objective number from 1 up).
pub fn parse(src: &str) -> Result<Spec> {
    parse_impl(src, None)
}

/// Parses a specification for an environment with `n_objectives` objectives: objectives beyond
/// `n_objectives` are errors with their spans.
pub fn parse_for(src: &str, n_objectives: usize) -> Result<Spec> {
    parse_impl(src, Some(n_objectives))
}

impl std::str::FromStr for Spec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Spec> {
        parse(s)
    }
}

pub(crate) fn parse_impl(src: &str, n_objectives: Option<usize>) -> Result<Spec> {
    let (tokens, lex_diags) = lex(src);
    let mut diags = validate(src, &tokens, n_objectives);
    if !lex_diags.is_empty() {
        diags.extend(lex_diags);
        diags.sort_by_key(|d| (d.span.start, d.span.end));
        return Err(Error::Syntax(diags));
    }
    let parsed = Parser { src, toks: &tokens }.run();
    match parsed {
        Ok(spec) if diags.is_empty() => Ok(spec),
        Ok(_) => Err(Error::Syntax(diags)),
        Err(d) => {
            diags.push(d);
            diags.sort_by_key(|d| (d.span.start, d.span.end));
            Err(Error::Syntax(diags))
        }
    }
}

fn validate(src: &str, tokens: &[Token], n_objectives: Option<usize>) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    for t in tokens {
        let text = &src[t.span.clone()];
        match t.kind {
            TokenKind::Obj(0) => diags.push(
                Diagnostic::new(
                    "there is no objective `o0`: objectives are numbered from 1",
                    t.span.clone(),
                    "objective 0",
                )
                .with_help("the first objective is `o1`"),
            ),
            TokenKind::Obj(n) => {
                if let Some(max) = n_objectives.filter(|&m| n > m) {
                    let help = match max {
                        0 => "this environment has no objectives".to_string(),
                        1 => "the only objective is `o1`".to_string(),
                        m => format!("use `o1` … `o{m}`"),
                    };
                    diags.push(
                        Diagnostic::new(
                            format!(
                                "objective `{text}` does not exist: the environment has {max} objective{}",
                                if max == 1 { "" } else { "s" }
                            ),
                            t.span.clone(),
                            format!("no objective {n}"),
                        )
                        .with_help(help),
                    )
                }
            }
            TokenKind::Num(v) if !(0.0..=1.0).contains(&v) => diags.push(
                Diagnostic::new(
                    format!("constant `{text}` is outside [0, 1]"),
                    t.span.clone(),
                    "out of range",
                )
                .with_help("rewards are in [0, 1], so comparisons use constants between 0 and 1"),
            ),
            _ => {}
        }
    }
    diags
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum OperandKind {
    /// `oN` (never on the stack: the comparison look-ahead consumes it) or `!oN`.
    Atom,
    /// `oN >= c`, `oN <= c`.
    Compare,
    /// `( … )`.
    Group,
    /// `a & b`, `a | b`.
    Expr,
}

struct Operand {
    spec: Spec,
    span: Range<usize>,
    depth: usize,
    kind: OperandKind,
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum BinOp {
    And,
    Or,
}

impl BinOp {
    fn prec(self) -> u8 {
        match self {
            BinOp::Or => 1,
            BinOp::And => 2,
        }
    }
}

enum StackOp {
    Paren(Range<usize>),
    Bin(BinOp, Range<usize>),
}

struct Parser<'a> {
    src: &'a str,
    toks: &'a [Token],
}

impl<'a> Parser<'a> {
    fn text(&self, i: usize) -> &'a str {
        &self.src[self.toks[i].span.clone()]
    }

    fn short(&self, i: usize) -> String {
        let t = self.text(i);
        format!("`{t}`")
    }

    fn kind(&self, i: usize) -> Option<TokenKind> {
        self.toks.get(i).map(|t| t.kind)
    }

    fn span(&self, i: usize) -> Range<usize> {
        self.toks[i].span.clone()
    }

    fn run(&self) -> std::result::Result<Spec, Diagnostic> {
        if self.toks.is_empty() {
            return Err(Diagnostic::new(
                "empty specification",
                0..self.src.len(),
                "nothing to parse",
            )
            .with_help("write a specification such as `o1 & !o2` or `o1 >= .5 | o3`"));
        }
        let mut operands: Vec<Operand> = Vec::new();
        let mut ops: Vec<StackOp> = Vec::new();
        let mut i = 0;
        loop {
            // Expecting an operand.
            match self.kind(i) {
                None => return Err(self.missing_operand_at_end(i)),
                Some(TokenKind::LParen) => {
                    ops.push(StackOp::Paren(self.span(i)));
                    i += 1;
                    continue;
                }
                Some(TokenKind::Obj(n)) => {
                    let (op, next) = (self.kind(i + 1), i + 2);
                    match op {
                        Some(TokenKind::Ge | TokenKind::Le) => {
                            let c = self.constant(i + 1)?;
                            let spec = if op == Some(TokenKind::Ge) {
                                Spec::Ge(n, c)
                            } else {
                                Spec::Le(n, c)
                            };
                            let span = self.toks[i].span.start..self.toks[next].span.end;
                            operands.push(Operand {
                                spec,
                                span,
                                depth: 1,
                                kind: OperandKind::Compare,
                            });
                            i = next + 1;
                        }
                        _ => {
                            operands.push(Operand {
                                spec: Spec::Obj(n),
                                span: self.span(i),
                                depth: 1,
                                kind: OperandKind::Atom,
                            });
                            i += 1;
                        }
                    }
                }
                Some(TokenKind::Not) => {
                    let spec = self.negation(i)?;
                    let span = self.toks[i].span.start..self.toks[i + 1].span.end;
                    operands.push(Operand {
                        spec,
                        span,
                        depth: 1,
                        kind: OperandKind::Atom,
                    });
                    i += 2;
                }
                Some(TokenKind::Num(_)) => {
                    return Err(Diagnostic::new(
                        "a constant can only follow `>=` or `<=`",
                        self.span(i),
                        "constant without a comparison",
                    )
                    .with_help("compare an objective with it, e.g. `o1 >= .5`"));
                }
                Some(TokenKind::And | TokenKind::Or) => return Err(self.operator_without_left(i)),
                Some(TokenKind::RParen) => return Err(self.rparen_without_operand(i)),
                Some(TokenKind::Ge | TokenKind::Le) => {
                    return Err(Diagnostic::new(
                        format!("comparison {} has no objective on its left", self.short(i)),
                        self.span(i),
                        "expected an objective before this",
                    )
                    .with_help("a comparison is written `oN >= c` or `oN <= c`"));
                }
            }
            // Expecting an operator (or `)` or the end).
            loop {
                match self.kind(i) {
                    None => {
                        reduce_all(&mut operands, &mut ops)?;
                        if let Some(StackOp::Paren(span)) = ops.last() {
                            let unclosed = ops
                                .iter()
                                .filter(|o| matches!(o, StackOp::Paren(_)))
                                .count();
                            let mut d = Diagnostic::new(
                                "unclosed parenthesis",
                                span.clone(),
                                "this `(` is never closed",
                            )
                            .with_help("add a `)` to close it");
                            if unclosed > 1 {
                                d.message =
                                    format!("unclosed parenthesis ({unclosed} are unclosed)");
                            }
                            return Err(d);
                        }
                        let top = operands.pop().expect("one operand left");
                        return Ok(top.spec);
                    }
                    Some(TokenKind::And | TokenKind::Or) => {
                        let op = if self.kind(i) == Some(TokenKind::And) {
                            BinOp::And
                        } else {
                            BinOp::Or
                        };
                        while let Some(StackOp::Bin(top, _)) = ops.last() {
                            if top.prec() >= op.prec() {
                                reduce_one(&mut operands, &mut ops)?;
                            } else {
                                break;
                            }
                        }
                        ops.push(StackOp::Bin(op, self.span(i)));
                        i += 1;
                        break;
                    }
                    Some(TokenKind::RParen) => {
                        reduce_all(&mut operands, &mut ops)?;
                        match ops.pop() {
                            Some(StackOp::Paren(open)) => {
                                let top = operands.last_mut().expect("operand inside parentheses");
                                top.span = open.start..self.toks[i].span.end;
                                top.kind = OperandKind::Group;
                            }
                            _ => {
                                return Err(Diagnostic::new(
                                    "unmatched `)`",
                                    self.span(i),
                                    "no `(` to close",
                                )
                                .with_help("remove it or add a `(` before it"));
                            }
                        }
                        i += 1;
                    }
                    Some(TokenKind::Ge | TokenKind::Le) => {
                        let prev = operands.last().expect("an operand");
                        let d = match prev.kind {
                            OperandKind::Compare => Diagnostic::new(
                                "comparisons cannot be chained",
                                self.span(i),
                                "second comparison",
                            )
                            .with_help("join two comparisons with `&`, e.g. `o1 >= .2 & o1 <= .8`"),
                            _ => Diagnostic::new(
                                format!(
                                    "a comparison needs an objective on its left, not `{}`",
                                    &self.src[prev.span.clone()]
                                ),
                                prev.span.start..self.toks[i].span.end,
                                "only `oN >= c` and `oN <= c` are comparisons",
                            )
                            .with_help("compare a single objective, e.g. `o1 >= .5`"),
                        };
                        return Err(d);
                    }
                    Some(TokenKind::Num(_))
                        if operands.last().is_some_and(|o| o.kind == OperandKind::Atom) =>
                    {
                        let prev = operands.last().expect("an operand");
                        let p = &self.src[prev.span.clone()];
                        return Err(Diagnostic::new(
                            format!("missing `>=` or `<=` between `{p}` and {}", self.short(i)),
                            self.span(i),
                            "expected a comparison before this constant",
                        )
                        .with_help(format!(
                            "write `{p} >= {}` or `{p} <= {}`",
                            self.text(i),
                            self.text(i)
                        )));
                    }
                    Some(_) => {
                        return Err(Diagnostic::new(
                            format!(
                                "missing operator between {} and {}",
                                self.short(i - 1),
                                self.short(i)
                            ),
                            self.span(i),
                            "expected `&` or `|` before this",
                        )
                        .with_help("join specifications with `&` (and) or `|` (or)"));
                    }
                }
            }
        }
    }

    /// The constant after the comparison at `i`.
    fn constant(&self, i: usize) -> std::result::Result<f32, Diagnostic> {
        let op = self.short(i);
        let example = format!("e.g. `{} {} .5`", self.text(i - 1), self.text(i));
        match self.kind(i + 1) {
            Some(TokenKind::Num(c)) => Ok(c),
            None => Err(Diagnostic::new(
                format!("missing constant after {op} at the end of the input"),
                self.span(i),
                "expected a constant after this",
            )
            .with_help(format!(
                "a comparison needs a constant in [0, 1], {example}"
            ))),
            Some(TokenKind::Not) if matches!(self.kind(i + 2), Some(TokenKind::Num(_))) => {
                Err(Diagnostic::new(
                    "negative constant: constants are in [0, 1]",
                    self.toks[i + 1].span.start..self.toks[i + 2].span.end,
                    "negative",
                )
                .with_help("rewards are in [0, 1], so comparisons use constants between 0 and 1"))
            }
            Some(k) => Err(Diagnostic::new(
                format!("expected a constant after {op}, found {}", k.describe()),
                self.span(i + 1),
                "expected a constant here",
            )
            .with_help(format!(
                "a comparison needs a constant in [0, 1], {example}"
            ))),
        }
    }

    /// The negated objective at `i` (a `!` token).
    fn negation(&self, i: usize) -> std::result::Result<Spec, Diagnostic> {
        let bang = self.short(i);
        match self.kind(i + 1) {
            Some(TokenKind::Obj(n)) => {
                if let Some(TokenKind::Ge | TokenKind::Le) = self.kind(i + 2) {
                    let flip = if self.kind(i + 2) == Some(TokenKind::Ge) {
                        "<="
                    } else {
                        ">="
                    };
                    return Err(Diagnostic::new(
                        "a negated objective cannot be compared",
                        self.toks[i].span.start..self.toks[i + 2].span.end,
                        "comparison of a negation",
                    )
                    .with_help(format!(
                        "compare the objective itself: `!o{n} {} c` is `o{n} {flip} 1 - c`",
                        self.text(i + 2)
                    )));
                }
                Ok(Spec::NotObj(n))
            }
            Some(TokenKind::LParen) => {
                // Find the matching `)` so the whole negated group is underlined.
                let mut depth = 0usize;
                let mut end = self.toks[i + 1].span.end;
                for t in &self.toks[i + 1..] {
                    match t.kind {
                        TokenKind::LParen => depth += 1,
                        TokenKind::RParen => {
                            depth -= 1;
                            if depth == 0 {
                                end = t.span.end;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                Err(Diagnostic::new(
                    "negation applies only to objectives in this grammar, not to parenthesised expressions",
                    self.toks[i].span.start..end,
                    "negated group",
                )
                .with_help("push the negation inwards with De Morgan's laws: `!(o1 & o2)` is `!o1 | !o2`"))
            }
            Some(TokenKind::Not) => Err(Diagnostic::new(
                "double negation is not in the grammar",
                self.toks[i].span.start..self.toks[i + 1].span.end,
                "two negations",
            )
            .with_help("`!!oN` is just `oN`")),
            Some(TokenKind::Num(_)) => Err(Diagnostic::new(
                "negation applies only to objectives, not to constants",
                self.toks[i].span.start..self.toks[i + 1].span.end,
                "negated constant",
            )
            .with_help("constants are in [0, 1]; negate an objective instead, e.g. `!o1`")),
            None => Err(Diagnostic::new(
                format!("missing objective after {bang} at the end of the input"),
                self.span(i),
                "expected an objective after this",
            )
            .with_help("negation is written `!oN`")),
            Some(k) => Err(Diagnostic::new(
                format!("expected an objective after {bang}, found {}", k.describe()),
                self.span(i + 1),
                "expected an objective here",
            )
            .with_help("negation is written `!oN`")),
        }
    }

    fn missing_operand_at_end(&self, i: usize) -> Diagnostic {
        let prev = i - 1; // i > 0: the input is not empty
        match self.kind(prev) {
            Some(TokenKind::LParen) => Diagnostic::new(
                "missing specification after `(` at the end of the input",
                self.span(prev),
                "this `(` is never closed",
            ),
            _ => Diagnostic::new(
                format!(
                    "missing specification after {} at the end of the input",
                    self.short(prev)
                ),
                self.span(prev),
                "this operator has no right-hand side",
            )
            .with_help("complete the specification or remove the operator"),
        }
    }

    fn operator_without_left(&self, i: usize) -> Diagnostic {
        let op = self.short(i);
        match i.checked_sub(1).and_then(|p| self.kind(p)) {
            Some(TokenKind::And | TokenKind::Or) => Diagnostic::new(
                format!(
                    "missing specification between {} and {op}",
                    self.short(i - 1)
                ),
                self.toks[i - 1].span.start..self.toks[i].span.end,
                "two operators in a row",
            )
            .with_help("remove one operator or put a specification between them"),
            Some(TokenKind::LParen) => Diagnostic::new(
                format!("missing specification between `(` and {op}"),
                self.span(i),
                "nothing on the left of this operator",
            ),
            _ => Diagnostic::new(
                format!("the specification starts with the operator {op}"),
                self.span(i),
                "nothing on the left of this operator",
            )
            .with_help("an operator joins two specifications, e.g. `o1 & o2`"),
        }
    }

    fn rparen_without_operand(&self, i: usize) -> Diagnostic {
        match i.checked_sub(1).and_then(|p| self.kind(p)) {
            Some(TokenKind::LParen) => Diagnostic::new(
                "empty parentheses",
                self.toks[i - 1].span.start..self.toks[i].span.end,
                "nothing inside",
            )
            .with_help("put a specification inside or remove them"),
            Some(TokenKind::And | TokenKind::Or) => Diagnostic::new(
                format!(
                    "missing specification between {} and `)`",
                    self.short(i - 1)
                ),
                self.span(i - 1),
                "this operator has no right-hand side",
            ),
            _ => Diagnostic::new("unmatched `)`", self.span(i), "no `(` to close")
                .with_help("remove it"),
        }
    }
}

fn reduce_one(
    operands: &mut Vec<Operand>,
    ops: &mut Vec<StackOp>,
) -> std::result::Result<(), Diagnostic> {
    let Some(StackOp::Bin(op, op_span)) = ops.pop() else {
        unreachable!("reduce_one on a binary operator")
    };
    let r = operands.pop().expect("right operand");
    let l = operands.pop().expect("left operand");
    // `depth` counts atoms as 1, so a path of MAX_DEPTH operators has depth MAX_DEPTH + 1.
    let depth = l.depth.max(r.depth) + 1;
    if depth > MAX_DEPTH + 1 {
        // A flat chain `o1 & o1 & …` builds a tree one level deeper per operator (left
        // associativity), so it meets the same limit; say so rather than call it nesting.
        let message = if r.depth == 1 {
            format!(
                "specification too long: a chain of more than {MAX_DEPTH} `&` / `|` operators \
                 (each adds a level to the tree)"
            )
        } else {
            format!("specification nested too deeply (more than {MAX_DEPTH} levels of operators)")
        };
        return Err(Diagnostic::new(message, op_span, "limit reached here")
            .with_help("split it into smaller specifications"));
    }
    let (ls, rs) = (Box::new(l.spec), Box::new(r.spec));
    let spec = match op {
        BinOp::And => Spec::And(ls, rs),
        BinOp::Or => Spec::Or(ls, rs),
    };
    operands.push(Operand {
        spec,
        span: l.span.start..r.span.end,
        depth,
        kind: OperandKind::Expr,
    });
    Ok(())
}

fn reduce_all(
    operands: &mut Vec<Operand>,
    ops: &mut Vec<StackOp>,
) -> std::result::Result<(), Diagnostic> {
    while let Some(StackOp::Bin(..)) = ops.last() {
        reduce_one(operands, ops)?;
    }
    Ok(())
}
