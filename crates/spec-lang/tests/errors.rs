//! Every bad input of the issue gets its own clear message, with a byte span and a label.

use std::time::{Duration, Instant};

use spec_lang::{Diagnostic, Error, Spec, parse, parse_for};

/// The diagnostics of a source that must fail.
fn diags(src: &str, n: Option<usize>) -> Vec<Diagnostic> {
    let r = match n {
        Some(n) => parse_for(src, n),
        None => parse(src),
    };
    match r {
        Err(e @ Error::Syntax(_)) => e.diagnostics().to_vec(),
        other => panic!("{src:?}: expected a syntax error, got {other:?}"),
    }
}

/// The first diagnostic; checks its message, span and that it has a label.
fn first(src: &str, n: Option<usize>, message: &str, span: std::ops::Range<usize>) -> Diagnostic {
    let d = diags(src, n).remove(0);
    assert_eq!(d.message, message, "{src:?}");
    assert_eq!(d.span, span, "{src:?}");
    assert!(!d.label.is_empty());
    assert!(d.span.end <= src.len());
    d
}

#[test]
fn the_issue_examples_have_distinct_messages() {
    let cases: Vec<(&str, Option<usize>, &str, std::ops::Range<usize>)> = vec![
        ("", None, "empty specification", 0..0),
        (
            "o0",
            None,
            "there is no objective `o0`: objectives are numbered from 1",
            0..2,
        ),
        (
            "o7",
            Some(3),
            "objective `o7` does not exist: the environment has 3 objectives",
            0..2,
        ),
        ("o1 >= 1.5", None, "constant `1.5` is outside [0, 1]", 6..9),
        (
            "o1 >=",
            None,
            "missing constant after `>=` at the end of the input",
            3..5,
        ),
        (
            "o1 & & o2",
            None,
            "missing specification between `&` and `&`",
            3..6,
        ),
        ("(o1 | o2", None, "unclosed parenthesis", 0..1),
        (
            "o1 o2",
            None,
            "missing operator between `o1` and `o2`",
            3..5,
        ),
        (
            "!(o1 & o2)",
            None,
            "negation applies only to objectives in this grammar, not to parenthesised expressions",
            0..10,
        ),
        ("o1 $ o2", None, "unexpected character `$`", 3..4),
    ];
    let mut messages = std::collections::HashSet::new();
    for (src, n, message, span) in cases {
        let d = first(src, n, message, span);
        assert!(messages.insert(d.message), "{src:?}: message not distinct");
    }
}

#[test]
fn labels_and_help() {
    let d = first("(o1 | o2", None, "unclosed parenthesis", 0..1);
    assert_eq!(d.label, "this `(` is never closed");
    let d = first(
        "!(o1 & o2)",
        None,
        "negation applies only to objectives in this grammar, not to parenthesised expressions",
        0..10,
    );
    assert!(d.help.unwrap().contains("`!o1 | !o2`"));
    let d = first(
        "o7",
        Some(3),
        "objective `o7` does not exist: the environment has 3 objectives",
        0..2,
    );
    assert_eq!(d.help.as_deref(), Some("use `o1` … `o3`"));
    let d = first(
        "o1 o2",
        None,
        "missing operator between `o1` and `o2`",
        3..5,
    );
    assert_eq!(d.label, "expected `&` or `|` before this");
    // `o7` is fine without an objective count.
    assert_eq!(parse("o7"), Ok(Spec::Obj(7)));
    // Unicode spans are in bytes.
    first(
        "¬o1 ∧ ∧ o2",
        None,
        "missing specification between `∧` and `∧`",
        5..12,
    );
}

#[test]
fn more_mistakes() {
    let cases = [
        ("   ", "empty specification", 0..3),
        (
            "o1 &",
            "missing specification after `&` at the end of the input",
            3..4,
        ),
        (
            "| o1",
            "the specification starts with the operator `|`",
            0..1,
        ),
        ("()", "empty parentheses", 0..2),
        ("o1 | o2)", "unmatched `)`", 7..8),
        ("(o1 &)", "missing specification between `&` and `)`", 4..5),
        ("o1 >= .5 >= .2", "comparisons cannot be chained", 9..11),
        (
            "(o1) >= .5",
            "a comparison needs an objective on its left, not `(o1)`",
            0..7,
        ),
        ("o1 .5", "missing `>=` or `<=` between `o1` and `.5`", 3..5),
        (".5", "a constant can only follow `>=` or `<=`", 0..2),
        ("!!o1", "double negation is not in the grammar", 0..2),
        ("!o1 >= .5", "a negated objective cannot be compared", 0..6),
        (
            "o1 >= -0.5",
            "negative constant: constants are in [0, 1]",
            6..10,
        ),
        (
            "o1 >= o2",
            "expected a constant after `>=`, found objective `o2`",
            6..8,
        ),
        (
            "not",
            "missing objective after `not` at the end of the input",
            0..3,
        ),
        ("!&", "expected an objective after `!`, found `&`", 1..2),
        (
            "o1 > .5",
            "strict comparison `>` is not in the language",
            3..4,
        ),
        ("o1 = .5", "`=` is not an operator", 3..4),
        ("o1 >= 1.2.3", "malformed number `1.2.3`", 6..11),
        ("o1 & foo", "unknown word `foo`", 5..8),
        ("o1 & o", "objective without a number", 5..6),
        (
            ">= .5",
            "comparison `>=` has no objective on its left",
            0..2,
        ),
        ("o1 | (o2 & (o3)", "unclosed parenthesis", 5..6),
        ("o1 & ☃", "unexpected character `☃`", 5..8),
    ];
    for (src, message, span) in cases {
        first(src, None, message, span);
    }
}

#[test]
fn value_errors_are_all_collected() {
    let d = diags("o0 & o9 >= 2 | o2 <= 1.5", Some(3));
    let msgs: Vec<_> = d.iter().map(|d| d.message.as_str()).collect();
    assert_eq!(
        msgs,
        vec![
            "there is no objective `o0`: objectives are numbered from 1",
            "objective `o9` does not exist: the environment has 3 objectives",
            "constant `2` is outside [0, 1]",
            "constant `1.5` is outside [0, 1]",
        ]
    );
    // With a structural error too, in source order.
    let d = diags("o0 o1", None);
    assert_eq!(d.len(), 2);
    assert_eq!(d[1].message, "missing operator between `o0` and `o1`");
    // Several stray characters are all reported.
    assert_eq!(diags("o1 $ o2 # o3", None).len(), 2);
    // The error's Display is the first message plus a count.
    let e = parse_for("o0 & o9", 3).unwrap_err();
    assert!(
        e.to_string().starts_with("there is no objective `o0`"),
        "{e}"
    );
    assert!(e.to_string().ends_with("(and 1 more error)"), "{e}");
}

fn quickly<T>(f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let r = f();
    assert!(
        t.elapsed() < Duration::from_secs(2),
        "took {:?}",
        t.elapsed()
    );
    r
}

/// A balanced spec of `2^k` atoms (depth k + 1).
fn balanced(k: u32, i: &mut usize) -> String {
    if k == 0 {
        *i += 1;
        return format!("o{}", *i % 3 + 1);
    }
    let op = if k.is_multiple_of(2) { "&" } else { "|" };
    format!("({} {op} {})", balanced(k - 1, i), balanced(k - 1, i))
}

#[test]
fn hundred_kilobyte_inputs() {
    // A valid one works.
    let src = balanced(14, &mut 0);
    assert!(src.len() > 100_000, "{}", src.len());
    let spec = quickly(|| parse_for(&src, 3)).unwrap();
    assert_eq!(spec.n_atoms(), 1 << 14);
    assert_eq!(parse(&spec.to_string()).as_ref(), Ok(&spec));
    // A 100 kB chain is deeper than the limit: a clear error, quickly.
    let chain = vec!["o1"; 20_000].join(" & ");
    let d = quickly(|| diags(&chain, None));
    assert_eq!(
        d[0].message,
        "specification too long: a chain of more than 1000 `&` / `|` operators (each adds a level to the tree)"
    );
    assert_eq!(
        d[0].span.start,
        chain.match_indices('&').nth(1000).unwrap().0
    );
    // A chain of exactly 1000 operators (1001 terms) is the limit and parses.
    let at_limit = vec!["o1"; 1001].join(" & ");
    assert_eq!(quickly(|| parse(&at_limit)).unwrap().depth(), 1001);
    let over = vec!["o1"; 1002].join(" | ");
    assert!(
        quickly(|| diags(&over, None))[0]
            .message
            .contains("chain of more than 1000")
    );
    assert_eq!(&chain[d[0].span.clone()], "&");
    // 100 kB of garbage: a bounded number of diagnostics.
    let junk = "$".repeat(100_000);
    let d = quickly(|| diags(&junk, None));
    assert_eq!(d.len(), spec_lang::lexer::MAX_LEX_DIAGNOSTICS);
    // 100 kB of whitespace around an atom.
    let padded = format!("{}o2{}", " ".repeat(50_000), "\n".repeat(50_000));
    assert_eq!(quickly(|| parse(&padded)), Ok(Spec::Obj(2)));
}

#[test]
fn ten_thousand_nested_parentheses_in_a_default_thread() {
    // std::thread::spawn uses the default (2 MiB) stack.
    std::thread::spawn(|| {
        let n = 10_000;
        let deep = format!("{}o1{}", "(".repeat(n), ")".repeat(n));
        assert_eq!(parse(&deep), Ok(Spec::Obj(1)));
        let unclosed = format!("{}o1{}", "(".repeat(n), ")".repeat(n - 1));
        let d = diags(&unclosed, None);
        assert_eq!(d[0].message, "unclosed parenthesis");
        assert_eq!(d[0].span, 0..1);
        let many = "(".repeat(n);
        assert_eq!(
            diags(&many, None)[0].message,
            "missing specification after `(` at the end of the input"
        );
        // Nested operators: deeper than the limit is an error, at the limit it works.
        let nested = format!("{}o1{}", "o1 & (".repeat(n), ")".repeat(n));
        assert_eq!(
            diags(&nested, None)[0].message,
            "specification nested too deeply (more than 1000 levels of operators)"
        );
        let ok = format!("{}o1{}", "o1 & (".repeat(1000), ")".repeat(1000));
        let spec = parse(&ok).unwrap();
        assert_eq!(spec.depth(), 1001);
        let over = format!("{}o1{}", "o1 & (".repeat(1001), ")".repeat(1001));
        assert!(diags(&over, None)[0].message.contains("nested too deeply"));
        assert_eq!(spec_lang::eval(&spec, &[0.5]), 0.5);
        assert_eq!(parse(&spec.to_string()), Ok(spec.clone()));
        drop(spec);
        let negated = format!("!{}o1{}", "(".repeat(n), ")".repeat(n));
        assert!(
            diags(&negated, None)[0]
                .message
                .starts_with("negation applies only to objectives")
        );
    })
    .join()
    .expect("no stack overflow");
}

#[test]
fn errors_are_values_not_panics() {
    // A sweep of short garbage: every input either parses or gives diagnostics with valid spans.
    let alphabet = [
        "o1", "o0", "!", "(", ")", "&", "|", ">=", "<=", ".5", "2", "$", " ", "¬", "or", "-", "1.",
        ".",
    ];
    let mut count = 0;
    for a in alphabet {
        for b in alphabet {
            for c in alphabet {
                let src = format!("{a}{b} {c}");
                match parse_for(&src, 2) {
                    Ok(spec) => assert_eq!(parse(&spec.to_string()), Ok(spec)),
                    Err(e) => {
                        assert!(!e.diagnostics().is_empty());
                        for d in e.diagnostics() {
                            assert!(
                                d.span.start <= d.span.end && d.span.end <= src.len(),
                                "{src:?} {d:?}"
                            );
                            assert!(
                                src.is_char_boundary(d.span.start)
                                    && src.is_char_boundary(d.span.end)
                            );
                        }
                        count += 1;
                    }
                }
            }
        }
    }
    assert!(count > 1000);
}
