//! Fuzzes the lexer and parser: any input either parses to a spec that round-trips through its
//! canonical text, or gives diagnostics whose spans lie inside the input on char boundaries.
#![no_main]

use libfuzzer_sys::fuzz_target;
use spec_lang::{Vocab, eval, parse, parse_for};

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    match parse_for(src, 6) {
        Ok(spec) => {
            let text = spec.to_string();
            assert_eq!(parse(&text).as_ref(), Ok(&spec), "{text}");
            let v = eval(&spec, &[0.0, 0.2, 0.5, 0.7, 1.0, 0.3]);
            assert!((0.0..=1.0).contains(&v));
            let _ = Vocab::new(6).encode(src);
        }
        Err(e) => {
            assert!(!e.diagnostics().is_empty());
            for d in e.diagnostics() {
                assert!(d.span.start <= d.span.end && d.span.end <= src.len());
                assert!(src.is_char_boundary(d.span.start) && src.is_char_boundary(d.span.end));
                assert!(!d.message.is_empty() && !d.label.is_empty());
            }
        }
    }
});
