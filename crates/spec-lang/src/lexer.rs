//! The lexer: source text to tokens with byte spans.
//!
//! Surface syntax (all forms of one row give the same token):
//!
//! | token | forms |
//! |---|---|
//! | objective | `o1`, `o2`, … (a lower-case `o` and a decimal number) |
//! | negation | `!`, `-`, `¬`, `not` |
//! | comparisons | `>=` / `≥`, `<=` / `≤` |
//! | conjunction | `&`, `∧`, `and` |
//! | disjunction | `\|`, `∨`, `or` |
//! | parentheses | `(`, `)` |
//! | constants | decimals: `0`, `.5`, `0.5`, `1`, `1.0` |
//!
//! Whitespace separates tokens and is otherwise ignored.

use std::ops::Range;

use crate::error::Diagnostic;

/// Most lexical diagnostics reported for one input (the rest are dropped).
pub const MAX_LEX_DIAGNOSTICS: usize = 16;

/// The kind of a token.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TokenKind {
    /// `(`
    LParen,
    /// `)`
    RParen,
    /// `&`, `∧`, `and`
    And,
    /// `|`, `∨`, `or`
    Or,
    /// `!`, `-`, `¬`, `not`
    Not,
    /// `>=`, `≥`
    Ge,
    /// `<=`, `≤`
    Le,
    /// `o<n>`: objective `n` as written (may be 0 or out of range: the parser validates it).
    Obj(usize),
    /// A decimal constant as written (may be out of [0, 1]: the parser validates it).
    Num(f32),
}

impl TokenKind {
    /// A short human description, for error messages.
    pub fn describe(&self) -> String {
        match self {
            TokenKind::LParen => "`(`".into(),
            TokenKind::RParen => "`)`".into(),
            TokenKind::And => "`&`".into(),
            TokenKind::Or => "`|`".into(),
            TokenKind::Not => "`!`".into(),
            TokenKind::Ge => "`>=`".into(),
            TokenKind::Le => "`<=`".into(),
            TokenKind::Obj(n) => format!("objective `o{n}`"),
            TokenKind::Num(_) => "a constant".into(),
        }
    }
}

/// A token and the byte range of its source text.
#[derive(Clone, Debug, PartialEq)]
pub struct Token {
    /// What the token is.
    pub kind: TokenKind,
    /// Where it is in the source.
    pub span: Range<usize>,
}

const VALID_SUMMARY: &str = "a specification uses objectives (`o1`, `o2`, …), `!`, `>=`, `<=`, constants in [0, 1], `&`, `|` and parentheses";

/// Splits `src` into tokens. Returns the tokens that could be read and the lexical errors
/// (unknown characters, malformed numbers, unknown words), at most [`MAX_LEX_DIAGNOSTICS`].
pub fn lex(src: &str) -> (Vec<Token>, Vec<Diagnostic>) {
    let bytes = src.as_bytes();
    let mut tokens = Vec::new();
    let mut diags = Vec::new();
    let mut i = 0;
    let push_diag = |diags: &mut Vec<Diagnostic>, d: Diagnostic| {
        if diags.len() < MAX_LEX_DIAGNOSTICS {
            diags.push(d);
        }
    };
    while i < src.len() {
        let c = src[i..].chars().next().expect("in bounds");
        let w = c.len_utf8();
        let start = i;
        let single = |kind| Some((kind, w));
        let simple = match c {
            '(' => single(TokenKind::LParen),
            ')' => single(TokenKind::RParen),
            '&' | '∧' => single(TokenKind::And),
            '|' | '∨' => single(TokenKind::Or),
            '!' | '-' | '¬' => single(TokenKind::Not),
            '≥' => single(TokenKind::Ge),
            '≤' => single(TokenKind::Le),
            '>' | '<' if bytes.get(i + 1) == Some(&b'=') => Some((
                if c == '>' {
                    TokenKind::Ge
                } else {
                    TokenKind::Le
                },
                2,
            )),
            _ => None,
        };
        if let Some((kind, len)) = simple {
            tokens.push(Token {
                kind,
                span: start..start + len,
            });
            i += len;
            continue;
        }
        if c.is_whitespace() {
            i += w;
            continue;
        }
        if c == '>' || c == '<' {
            let want = if c == '>' { ">=" } else { "<=" };
            push_diag(
                &mut diags,
                Diagnostic::new(
                    format!("strict comparison `{c}` is not in the language"),
                    start..start + 1,
                    "strict comparison",
                )
                .with_help(format!("only `>=` and `<=` exist: write `{want}`")),
            );
            i += 1;
            continue;
        }
        if c == '=' {
            let mut end = i + 1;
            while end < bytes.len() && matches!(bytes[end], b'=' | b'>' | b'<') {
                end += 1;
            }
            let text = &src[start..end];
            let help = match text {
                "=>" => "did you mean `>=`?".to_string(),
                "=<" => "did you mean `<=`?".to_string(),
                _ => "there is no equality test: use `>=` or `<=`".to_string(),
            };
            push_diag(
                &mut diags,
                Diagnostic::new(
                    format!("`{text}` is not an operator"),
                    start..end,
                    "unknown operator",
                )
                .with_help(help),
            );
            i = end;
            continue;
        }
        if c.is_ascii_digit() || c == '.' {
            let mut end = i;
            while end < bytes.len()
                && (bytes[end].is_ascii_alphanumeric() || bytes[end] == b'.' || bytes[end] == b'_')
            {
                end += 1;
            }
            let text = &src[start..end];
            match parse_decimal(text) {
                Some(v) => tokens.push(Token {
                    kind: TokenKind::Num(v),
                    span: start..end,
                }),
                None => push_diag(
                    &mut diags,
                    Diagnostic::new(
                        format!("malformed number `{text}`"),
                        start..end,
                        "not a decimal constant",
                    )
                    .with_help("constants are decimals in [0, 1] such as `0`, `.5`, `0.25` or `1`"),
                ),
            }
            i = end;
            continue;
        }
        if c.is_ascii_alphabetic() || c == '_' {
            let mut end = i;
            while end < bytes.len() && (bytes[end].is_ascii_alphanumeric() || bytes[end] == b'_') {
                end += 1;
            }
            let text = &src[start..end];
            let span = start..end;
            match text {
                "and" => tokens.push(Token {
                    kind: TokenKind::And,
                    span,
                }),
                "or" => tokens.push(Token {
                    kind: TokenKind::Or,
                    span,
                }),
                "not" => tokens.push(Token {
                    kind: TokenKind::Not,
                    span,
                }),
                _ => match objective_number(text) {
                    Ok(n) => tokens.push(Token {
                        kind: TokenKind::Obj(n),
                        span,
                    }),
                    Err(d) => push_diag(&mut diags, d.at(span)),
                },
            }
            i = end;
            continue;
        }
        push_diag(
            &mut diags,
            Diagnostic::new(
                format!("unexpected character `{}`", c.escape_debug()),
                start..start + w,
                "not part of the language",
            )
            .with_help(VALID_SUMMARY),
        );
        i += w;
    }
    (tokens, diags)
}

/// A diagnostic waiting for its span.
struct Pending(Diagnostic);

impl Pending {
    fn at(mut self, span: Range<usize>) -> Diagnostic {
        self.0.span = span;
        self.0
    }
}

fn objective_number(text: &str) -> Result<usize, Pending> {
    let digits = text.strip_prefix('o').or_else(|| text.strip_prefix('O'));
    match digits {
        Some("") => Err(Pending(
            Diagnostic::new("objective without a number", 0..0, "missing number")
                .with_help("objectives are written `o1`, `o2`, … (numbered from 1)"),
        )),
        Some(d) if d.bytes().all(|b| b.is_ascii_digit()) => {
            if text.starts_with('O') {
                return Err(Pending(
                    Diagnostic::new(
                        format!("unknown word `{text}`"),
                        0..0,
                        "upper-case objective",
                    )
                    .with_help(format!("objectives are written in lower case: `o{d}`")),
                ));
            }
            d.parse::<usize>().map_err(|_| {
                Pending(Diagnostic::new(
                    format!("objective number `{d}` is too large"),
                    0..0,
                    "objective number overflows",
                ))
            })
        }
        _ => Err(Pending(
            Diagnostic::new(
                format!("unknown word `{text}`"),
                0..0,
                "not a keyword or objective",
            )
            .with_help("the words are `and`, `or`, `not`; objectives are written `o1`, `o2`, …"),
        )),
    }
}

/// Parses a decimal `digits* ('.' digits*)?` with at least one digit.
fn parse_decimal(text: &str) -> Option<f32> {
    let (int, frac) = match text.split_once('.') {
        Some((a, b)) => (a, b),
        None => (text, ""),
    };
    let ok = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if !ok(int) || !ok(frac) || (int.is_empty() && frac.is_empty()) {
        return None;
    }
    text.parse::<f32>().ok().filter(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(src: &str) -> Vec<TokenKind> {
        let (t, d) = lex(src);
        assert!(d.is_empty(), "{d:?}");
        t.into_iter().map(|t| t.kind).collect()
    }

    #[test]
    fn aliases_give_the_same_tokens() {
        use TokenKind::*;
        let want = vec![
            Not,
            Obj(3),
            And,
            LParen,
            Obj(1),
            Ge,
            Num(0.5),
            Or,
            Obj(2),
            Le,
            Num(1.0),
            RParen,
        ];
        for src in [
            "!o3 & (o1 >= .5 | o2 <= 1)",
            "-o3 ∧ (o1 ≥ 0.5 ∨ o2 ≤ 1.0)",
            "¬o3 and (o1>=.5 or o2<=1)",
            "not o3&(o1 >= 0.50|o2 <= 1.)",
        ] {
            assert_eq!(kinds(src), want, "{src}");
        }
    }

    #[test]
    fn spans_are_bytes() {
        let (t, _) = lex("¬o12 ≥ .5");
        let spans: Vec<_> = t.iter().map(|t| t.span.clone()).collect();
        assert_eq!(spans, vec![0..2, 2..5, 6..9, 10..12]);
    }

    #[test]
    fn lexical_errors() {
        let (_, d) = lex("o1 $ o2");
        assert_eq!(d[0].message, "unexpected character `$`");
        assert_eq!(d[0].span, 3..4);
        let (_, d) = lex("o1 > .5");
        assert_eq!(d[0].message, "strict comparison `>` is not in the language");
        let (_, d) = lex("o1 => .5");
        assert_eq!(d[0].help.as_deref(), Some("did you mean `>=`?"));
        let (_, d) = lex("o1 >= 1.2.3");
        assert_eq!(d[0].message, "malformed number `1.2.3`");
        assert_eq!(d[0].span, 6..11);
        let (_, d) = lex("foo");
        assert_eq!(d[0].message, "unknown word `foo`");
        let (_, d) = lex("o");
        assert_eq!(d[0].message, "objective without a number");
        let (_, d) = lex("O1");
        assert_eq!(
            d[0].help.as_deref(),
            Some("objectives are written in lower case: `o1`")
        );
        let (_, d) = lex("o99999999999999999999999");
        assert!(d[0].message.contains("too large"));
        let (_, d) = lex(&"$".repeat(1000));
        assert_eq!(d.len(), MAX_LEX_DIAGNOSTICS);
    }
}
