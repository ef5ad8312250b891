//! The token vocabulary of the encoder: a fixed list of tokens with stable ids.
//!
//! Id layout (fixed; a vocabulary for `max_objectives = N` has `18 + N` tokens):
//!
//! | ids | tokens |
//! |---|---|
//! | 0 | `(` |
//! | 1 | `)` |
//! | 2 | `&` |
//! | 3 | `\|` |
//! | 4 | `!` |
//! | 5 | `>=` |
//! | 6 | `<=` |
//! | 7 ..= 17 | constants `0`, `.1`, `.2`, …, `.9`, `1` (id `7 + k` is `k / 10`) |
//! | 18 ..= 17 + N | objectives `o1` … `oN` (id `17 + n` is `on`) |
//! | `CONST_VALUE \| c.to_bits()` | any other constant `c` in [0, 1] (e.g. `.75`) |
//!
//! Ids never depend on `N` except for how many objective tokens exist, so a vocabulary for
//! more objectives extends one for fewer. Aliases (`and`, `∧`, `¬`, `≥`, …) map to the same ids.
//!
//! # Constants off the tenths grid
//! The one-hot vocabulary has a token for each tenth. Every other constant in [0, 1] is encoded
//! by value: its id carries the constant's `f32` bits (flag [`CONST_VALUE`]), and the encoder's
//! input for it is the linear interpolation of the one-hot vectors of the two nearest tenths
//! ([`input_rows`]: `.75` is ½·`.7` + ½·`.8`, `.71` is .9·`.7` + .1·`.8`). The input is thus a
//! continuous, piecewise-linear function of the constant that equals the one-hot vector on the
//! grid, so encodings of grid constants are unchanged and every agent trained on tenths reads
//! any constant; an agent also trained on constants off the grid reads them better.

use serde::{Deserialize, Serialize};

use crate::ast::Spec;
use crate::error::{Diagnostic, Error, Result};
use crate::lexer::{TokenKind, lex};
use crate::parser::parse_impl;

/// Id of `(`.
pub const LPAREN: u32 = 0;
/// Id of `)`.
pub const RPAREN: u32 = 1;
/// Id of `&`.
pub const AND: u32 = 2;
/// Id of `|`.
pub const OR: u32 = 3;
/// Id of `!`.
pub const NOT: u32 = 4;
/// Id of `>=`.
pub const GE: u32 = 5;
/// Id of `<=`.
pub const LE: u32 = 6;
/// Id of the constant `0`; constant `k / 10` has id `CONST0 + k`.
pub const CONST0: u32 = 7;
/// Number of constant tokens (0, .1, …, 1).
pub const N_CONSTANTS: u32 = 11;
/// Id of `o1`; objective `n` has id `OBJ1 + n - 1`.
pub const OBJ1: u32 = CONST0 + N_CONSTANTS;
/// Flag of the id of a constant off the tenths grid: the id is `CONST_VALUE | c.to_bits()`.
/// The bits of any `c` in [0, 1] are at most `0x3F80_0000 < 1 << 30`, so the flag is
/// unambiguous and every id is below `1 << 31`: it fits the `i32` of a backend's Int tensor.
pub const CONST_VALUE: u32 = 1 << 30;

/// The constants the vocabulary can encode, in id order: `k / 10` for k = 0..=10 (as `f32`).
pub fn grid_constant(k: u32) -> f32 {
    k as f32 / 10.0
}

/// The grid index `k` of a constant equal (as `f32`) to `k / 10`, if any.
pub fn grid_index(c: f32) -> Option<u32> {
    if !(0.0..=1.0).contains(&c) {
        return None;
    }
    let k = (c * 10.0).round() as u32;
    (grid_constant(k) == c).then_some(k)
}

/// The id of the constant `c`: `CONST0 + k` if `c` is `k / 10`, `CONST_VALUE | c.to_bits()`
/// for any other `c` in [0, 1], `None` outside [0, 1] (and for NaN).
pub fn constant_id(c: f32) -> Option<u32> {
    if !(0.0..=1.0).contains(&c) {
        return None;
    }
    Some(match grid_index(c) {
        Some(k) => CONST0 + k,
        None => CONST_VALUE | c.to_bits(),
    })
}

/// The constant a token id stands for, if it is a constant token (on the grid or off it).
pub fn constant_of(id: u32) -> Option<f32> {
    if id & CONST_VALUE != 0 {
        let c = f32::from_bits(id & !CONST_VALUE);
        (0.0..=1.0).contains(&c).then_some(c)
    } else if (CONST0..CONST0 + N_CONSTANTS).contains(&id) {
        Some(grid_constant(id - CONST0))
    } else {
        None
    }
}

/// The encoder's input for token `id` as a weighted sum of two one-hot rows,
/// `[(row, weight), (row, weight)]`: `[(id, 1), (id, 0)]` for every token of the one-hot
/// vocabulary; for a constant `c` off the grid, with `x = 10c` and `k = min(⌊x⌋, 9)`, the
/// tenths `k` and `k + 1` weighted `1 − (x − k)` and `x − k` (module docs). An id with the
/// flag whose bits are not a constant in [0, 1] maps to `[(id, 1), (id, 0)]`, an id outside
/// the vocabulary (the encoder clamps those, like padding).
pub fn input_rows(id: u32) -> [(u32, f32); 2] {
    match (id & CONST_VALUE != 0).then(|| constant_of(id)).flatten() {
        Some(c) => {
            let x = c * 10.0;
            let k = (x.floor() as u32).min(N_CONSTANTS - 2);
            let f = x - k as f32;
            [(CONST0 + k, 1.0 - f), (CONST0 + k + 1, f)]
        }
        None => [(id, 1.0), (id, 0.0)],
    }
}

/// A fixed token vocabulary for specs over at most `max_objectives` objectives.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Vocab {
    /// Highest objective the vocabulary has a token for.
    pub max_objectives: usize,
    /// The token strings, indexed by id (kept so a saved vocabulary is self-describing).
    pub tokens: Vec<String>,
}

impl Vocab {
    /// The vocabulary for objectives `o1` … `o{max_objectives}` (layout in the module docs).
    pub fn new(max_objectives: usize) -> Vocab {
        let mut tokens: Vec<String> = ["(", ")", "&", "|", "!", ">=", "<="]
            .iter()
            .map(|s| s.to_string())
            .collect();
        tokens.extend((0..N_CONSTANTS).map(|k| crate::printer::format_constant(grid_constant(k))));
        tokens.extend((1..=max_objectives).map(|n| format!("o{n}")));
        Vocab {
            max_objectives,
            tokens,
        }
    }

    /// The number of tokens (the one-hot size).
    pub fn len(&self) -> usize {
        self.tokens.len()
    }

    /// Whether the vocabulary is empty (never, for [`Vocab::new`]).
    pub fn is_empty(&self) -> bool {
        self.tokens.is_empty()
    }

    /// The id of objective `n` (1-based), if the vocabulary has it.
    pub fn objective_id(&self, n: usize) -> Option<u32> {
        (1..=self.max_objectives)
            .contains(&n)
            .then(|| OBJ1 + n as u32 - 1)
    }

    /// Tokenises the SOURCE text `src` (so redundant parentheses are kept) after checking that it
    /// is a valid spec. Every constant in [0, 1] is encodable (off the tenths grid by value, see
    /// the module docs). Errors: any parse error ([`Error::Syntax`]), or [`Error::Unencodable`]
    /// with spans for objectives beyond `max_objectives`.
    pub fn encode(&self, src: &str) -> Result<Vec<u32>> {
        parse_impl(src, None)?;
        let (tokens, _) = lex(src);
        let mut ids = Vec::with_capacity(tokens.len());
        let mut diags = Vec::new();
        for t in &tokens {
            let id = match t.kind {
                TokenKind::LParen => LPAREN,
                TokenKind::RParen => RPAREN,
                TokenKind::And => AND,
                TokenKind::Or => OR,
                TokenKind::Not => NOT,
                TokenKind::Ge => GE,
                TokenKind::Le => LE,
                // The parser has checked that every constant lies in [0, 1].
                TokenKind::Num(c) => constant_id(c).expect("a valid spec's constant is in [0, 1]"),
                TokenKind::Obj(n) => match self.objective_id(n) {
                    Some(id) => id,
                    None => {
                        diags.push(
                            Diagnostic::new(
                                format!(
                                    "objective `o{n}` is not in the vocabulary, which has {} objective{}",
                                    self.max_objectives,
                                    if self.max_objectives == 1 { "" } else { "s" }
                                ),
                                t.span.clone(),
                                "beyond the vocabulary",
                            )
                            .with_help(format!("this vocabulary encodes `o1` … `o{}`", self.max_objectives)),
                        );
                        continue;
                    }
                },
            };
            ids.push(id);
        }
        if diags.is_empty() {
            Ok(ids)
        } else {
            Err(Error::Unencodable(diags))
        }
    }

    /// Tokenises `spec`'s canonical text (spans in errors refer to that text).
    pub fn encode_spec(&self, spec: &Spec) -> Result<Vec<u32>> {
        self.encode(&spec.to_string())
    }

    /// The token strings of `ids` (a constant off the grid by its canonical text, `<unk:ID>` for
    /// ids outside the vocabulary).
    pub fn token_strings(&self, ids: &[u32]) -> Vec<String> {
        ids.iter()
            .map(|&id| match self.tokens.get(id as usize) {
                Some(t) => t.clone(),
                None => match constant_of(id) {
                    Some(c) => crate::printer::format_constant(c),
                    None => format!("<unk:{id}>"),
                },
            })
            .collect()
    }

    /// The text of a token sequence: tokens joined by spaces, except after `(`, `!` and before
    /// `)` (so the canonical token sequence decodes to the canonical text).
    pub fn decode(&self, ids: &[u32]) -> String {
        let mut s = String::new();
        let mut prev: Option<u32> = None;
        for (&id, tok) in ids.iter().zip(self.token_strings(ids)) {
            let tight = matches!(prev, None | Some(LPAREN) | Some(NOT)) || id == RPAREN;
            if !tight {
                s.push(' ');
            }
            s.push_str(&tok);
            prev = Some(id);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse;

    #[test]
    fn layout() {
        let v = Vocab::new(3);
        assert_eq!(v.len(), 21);
        assert_eq!(
            v.token_strings(&(0..21).collect::<Vec<_>>()).join(" "),
            "( ) & | ! >= <= 0 .1 .2 .3 .4 .5 .6 .7 .8 .9 1 o1 o2 o3"
        );
        assert_eq!(v.token_strings(&[99]), vec!["<unk:99>"]);
        // A larger vocabulary extends a smaller one.
        assert_eq!(&Vocab::new(6).tokens[..21], &v.tokens[..]);
    }

    #[test]
    fn encodes_source_tokens() {
        let v = Vocab::new(3);
        let ids = v.encode("((o1)) and ¬o3 ≥ 0.5").err();
        assert!(ids.is_some(), "negated comparison is not a spec");
        let ids = v.encode("((o1)) and ¬o3 | o2 ≥ 0.50").unwrap();
        assert_eq!(v.decode(&ids), "((o1)) & !o3 | o2 >= .5");
        let spec = parse("o2 >= 1 & (o1 | !o3)").unwrap();
        let ids = v.encode_spec(&spec).unwrap();
        assert_eq!(
            ids,
            vec![
                OBJ1 + 1,
                GE,
                CONST0 + 10,
                AND,
                LPAREN,
                OBJ1,
                OR,
                NOT,
                OBJ1 + 2,
                RPAREN
            ]
        );
        assert_eq!(v.decode(&ids), spec.to_string());
    }

    #[test]
    fn unencodable() {
        let v = Vocab::new(3);
        let e = v.encode("o1 >= .55 & o4 | o5").unwrap_err();
        assert!(matches!(e, Error::Unencodable(_)));
        let d = e.diagnostics();
        assert_eq!(d.len(), 2);
        assert_eq!(
            d[0].message,
            "objective `o4` is not in the vocabulary, which has 3 objectives"
        );
        assert_eq!(d[0].span, 12..14);
        assert_eq!(d[1].span, 17..19);
        let e = v.encode("o1 &").unwrap_err();
        assert!(matches!(e, Error::Syntax(_)));
    }

    #[test]
    fn constants_off_the_grid() {
        let v = Vocab::new(3);
        let ids = v.encode("o1 >= .75 & o2 <= 0.125 | o3 >= .3").unwrap();
        assert_eq!(ids[2], CONST_VALUE | 0.75f32.to_bits());
        assert_eq!(ids[6], CONST_VALUE | 0.125f32.to_bits());
        assert_eq!(
            ids[10],
            CONST0 + 3,
            "grid constants keep their one-hot token"
        );
        assert_eq!(v.decode(&ids), "o1 >= .75 & o2 <= .125 | o3 >= .3");
        assert_eq!(
            v.encode_spec(&Spec::Ge(1, 0.25)).unwrap()[2],
            CONST_VALUE | 0.25f32.to_bits()
        );
        assert_eq!(constant_of(ids[2]), Some(0.75));
        assert_eq!(constant_of(CONST0 + 4), Some(0.4));
        assert_eq!(constant_of(OBJ1), None);
        assert_eq!(constant_of(CONST_VALUE | 1.5f32.to_bits()), None);
        assert_eq!(constant_id(1.5), None);
        assert_eq!(constant_id(f32::NAN), None);
        assert_eq!(constant_id(-0.0), Some(CONST0));
        // The interpolation weights: .75 halfway between .7 and .8; near 1 on the last interval.
        assert_eq!(input_rows(ids[2]), [(CONST0 + 7, 0.5), (CONST0 + 8, 0.5)]);
        let [(a, wa), (b, wb)] = input_rows(constant_id(0.99).unwrap());
        assert_eq!((a, b), (CONST0 + 9, CONST0 + 10));
        assert!((wa - 0.1).abs() < 1e-5 && (wb - 0.9).abs() < 1e-5);
        let [(a, wa), (b, wb)] = input_rows(constant_id(0.01).unwrap());
        assert_eq!((a, b), (CONST0, CONST0 + 1));
        assert!((wa - 0.9).abs() < 1e-5 && (wb - 0.1).abs() < 1e-5);
        assert_eq!(input_rows(AND), [(AND, 1.0), (AND, 0.0)]);
        assert_eq!(
            input_rows(CONST0 + 2),
            [(CONST0 + 2, 1.0), (CONST0 + 2, 0.0)]
        );
        for k in 0..1000u32 {
            let c = k as f32 / 1000.0;
            let [(_, wa), (_, wb)] = input_rows(constant_id(c).unwrap());
            assert!(
                (0.0..=1.0).contains(&wa) && (0.0..=1.0).contains(&wb),
                "{c}"
            );
            assert!((wa + wb - 1.0).abs() < 1e-6, "{c}");
        }
    }

    #[test]
    fn grid() {
        for k in 0..=10 {
            assert_eq!(grid_index(grid_constant(k)), Some(k));
            let text = crate::printer::format_constant(grid_constant(k));
            assert_eq!(grid_index(text.parse().unwrap()), Some(k));
        }
        assert_eq!(grid_index(0.55), None);
        assert_eq!(grid_index(-0.1), None);
        assert_eq!(grid_index(f32::NAN), None);
    }

    #[test]
    fn serde_round_trip() {
        let v = Vocab::new(4);
        let json = serde_json::to_string(&v).unwrap();
        assert_eq!(serde_json::from_str::<Vocab>(&json).unwrap(), v);
    }
}
