//! Property tests: round trips, semantics range, rewrites, generator, precedence.

use std::collections::HashSet;

use proptest::prelude::*;
use spec_lang::{
    CompiledSpec, GeneratorConfig, Spec, Vocab, agree, equivalent_variants, eval, eval_many,
    generate_unique, parse, parse_for,
};

const N_OBJ: usize = 4;

/// Constants anywhere in [0, 1] (any `f32`), or on the vocabulary's grid.
fn constant(grid: bool) -> BoxedStrategy<f32> {
    if grid {
        (0u32..=10).prop_map(|k| k as f32 / 10.0).boxed()
    } else {
        prop_oneof![0.0f32..=1.0, (0u32..=10).prop_map(|k| k as f32 / 10.0)].boxed()
    }
}

/// Random specs over `o1 … o{N_OBJ}`: all six node kinds, trees up to depth ~6.
fn spec(grid: bool) -> impl Strategy<Value = Spec> {
    let n = 1..=N_OBJ;
    let leaf = prop_oneof![
        n.clone().prop_map(Spec::Obj),
        n.clone().prop_map(Spec::NotObj),
        (n.clone(), constant(grid)).prop_map(|(n, c)| Spec::Ge(n, c)),
        (n, constant(grid)).prop_map(|(n, c)| Spec::Le(n, c)),
    ];
    leaf.prop_recursive(6, 40, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Spec::And(Box::new(a), Box::new(b))),
            (inner.clone(), inner).prop_map(|(a, b)| Spec::Or(Box::new(a), Box::new(b))),
        ]
    })
}

/// Reward vectors in [0, 1], often exactly on the constant grid (to hit threshold equality).
fn rewards(n_vectors: usize) -> impl Strategy<Value = Vec<f32>> {
    prop::collection::vec(
        prop_oneof![0.0f32..=1.0, (0u32..=10).prop_map(|k| k as f32 / 10.0)],
        n_vectors * N_OBJ,
    )
}

/// The canonical text with aliases: words, Unicode, `-`, extra spaces, `0.`-prefixed constants.
fn aliased(s: &Spec, style: u8) -> String {
    let t = s.to_string();
    match style % 3 {
        0 => t
            .replace(" & ", " and ")
            .replace(" | ", " or ")
            .replace('!', "not "),
        1 => t
            .replace('&', "∧")
            .replace('|', "∨")
            .replace('!', "¬")
            .replace(">=", "≥")
            .replace("<=", "≤"),
        _ => t
            .replace(" .", " 0.")
            .replace('!', "-")
            .replace(' ', "  ")
            .replace("(", "( "),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn print_parse_round_trip(s in spec(false)) {
        let text = s.to_string();
        prop_assert_eq!(parse(&text), Ok(s.clone()), "{}", text);
        prop_assert_eq!(parse_for(&text, N_OBJ), Ok(s.clone()));
        // Parentheses are minimal: removing any one pair changes the tree or fails to parse.
        let bytes = text.as_bytes();
        let mut open = Vec::new();
        for (i, &b) in bytes.iter().enumerate() {
            if b == b'(' {
                open.push(i);
            } else if b == b')' {
                let j = open.pop().unwrap();
                let without = format!("{}{}{}", &text[..j], &text[j + 1..i], &text[i + 1..]);
                prop_assert_ne!(parse(&without), Ok(s.clone()), "{} -> {}", text, without);
            }
        }
        for style in 0..3 {
            let alt = aliased(&s, style);
            prop_assert_eq!(parse(&alt), Ok(s.clone()), "{}", alt);
        }
    }

    #[test]
    fn semantics_in_unit_interval_and_evaluators_agree(s in spec(false), r in rewards(70)) {
        let c = CompiledSpec::new(&s);
        let mut batch = vec![0.0; 70];
        c.eval_batch(&r, N_OBJ, &mut batch);
        let many = eval_many(std::slice::from_ref(&c), &r, N_OBJ);
        for (v, row) in r.chunks(N_OBJ).enumerate() {
            let x = eval(&s, row);
            prop_assert!((0.0..=1.0).contains(&x), "{} on {:?} = {}", s, row, x);
            prop_assert_eq!(c.eval(row), x);
            prop_assert_eq!(batch[v], x);
            prop_assert_eq!(many[v], x);
        }
    }

    #[test]
    fn precedence_and_associativity(a in spec(true), b in spec(true), c in spec(true)) {
        let p = |t: String| parse(&t).unwrap();
        prop_assert_eq!(p(format!("({a}) | ({b}) & ({c})")), p(format!("({a}) | (({b}) & ({c}))")));
        prop_assert_eq!(p(format!("({a}) & ({b}) | ({c})")), p(format!("(({a}) & ({b})) | ({c})")));
        prop_assert_eq!(p(format!("({a}) & ({b}) & ({c})")), p(format!("(({a}) & ({b})) & ({c})")));
        prop_assert_eq!(p(format!("({a}) | ({b}) | ({c})")), p(format!("(({a}) | ({b})) | ({c})")));
        let abc = p(format!("({a}) | ({b}) & ({c})"));
        prop_assert_eq!(abc, Spec::Or(Box::new(a), Box::new(Spec::And(Box::new(b), Box::new(c)))));
    }

    #[test]
    fn vocab_encodes_grid_specs(s in spec(true)) {
        let v = Vocab::new(N_OBJ);
        let ids = v.encode_spec(&s).unwrap();
        prop_assert!(ids.iter().all(|&i| (i as usize) < v.len()));
        prop_assert_eq!(v.decode(&ids), s.to_string());
        prop_assert_eq!(v.encode(&aliased(&s, 1)).unwrap(), ids);
        prop_assert!(Vocab::new(s.max_objective() - 1).encode_spec(&s).is_err());
    }

    #[test]
    fn vocab_encodes_any_constant(s in spec(false)) {
        // Off the grid a constant's id carries its value: decoding gives the canonical text
        // back, and the encoder's input is a convex mix of two neighbouring tenths' one-hots.
        let v = Vocab::new(N_OBJ);
        let ids = v.encode_spec(&s).unwrap();
        prop_assert_eq!(v.decode(&ids), s.to_string());
        prop_assert_eq!(v.encode(&aliased(&s, 1)).unwrap(), ids.clone());
        for &id in &ids {
            let [(a, wa), (b, wb)] = spec_lang::vocab::input_rows(id);
            prop_assert!((a as usize) < v.len() && (b as usize) < v.len());
            prop_assert!(wa >= 0.0 && wb >= 0.0 && (wa + wb - 1.0).abs() < 1e-6);
            if let Some(c) = spec_lang::vocab::constant_of(id) {
                // The mix's value: row CONST0 + k stands for k / 10.
                let at = |r: u32| (r - spec_lang::vocab::CONST0) as f32 / 10.0;
                prop_assert!((wa * at(a) + wb * at(b) - c).abs() < 1e-5, "{} {}", c, id);
            }
        }
    }

    #[test]
    fn parser_never_panics(src in "[o0-9!()&|<>=. ¬∧∨≥adnort$-]{0,40}") {
        match parse_for(&src, 3) {
            Ok(s) => prop_assert_eq!(parse(&s.to_string()), Ok(s)),
            Err(e) => {
                prop_assert!(!e.diagnostics().is_empty());
                for d in e.diagnostics() {
                    prop_assert!(d.span.end <= src.len() && src.is_char_boundary(d.span.start) && src.is_char_boundary(d.span.end));
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn rewrites_keep_the_value(s in spec(true), seed in any::<u64>(), r in rewards(200)) {
        let variants = equivalent_variants(&s, 25, seed);
        // Variants are at most MAX_VARIANT_LEN (120) characters, so a spec near that length has
        // little room to be rewritten; the generator's specs are at most 90.
        if s.to_string().len() <= 90 {
            prop_assert!(variants.len() >= 20, "{} gave {} variants", s, variants.len());
        }
        let v = Vocab::new(N_OBJ);
        for text in &variants {
            let w = parse_for(text, N_OBJ).unwrap();
            prop_assert!(agree(&s, &w, &r, N_OBJ), "{} vs {}", s, text);
            prop_assert!(v.encode(text).is_ok(), "{}", text);
        }
        prop_assert_eq!(variants.iter().collect::<HashSet<_>>().len(), variants.len());
    }

    #[test]
    fn generator_output_parses_and_is_unique(n in 1usize..=6, seed in any::<u64>()) {
        let specs = generate_unique(&GeneratorConfig::new(n), 300, seed);
        prop_assert_eq!(specs.len(), 300);
        let mut seen = HashSet::new();
        let v = Vocab::new(n);
        for s in &specs {
            let text = s.to_string();
            prop_assert_eq!(parse_for(&text, n), Ok(s.clone()));
            prop_assert!(text.len() <= 90);
            prop_assert!(v.encode_spec(s).is_ok());
            prop_assert!(seen.insert(text));
        }
    }
}
