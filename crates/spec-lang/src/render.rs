//! Rendering of spec-language errors as the CLI prints them: the source line with a caret under
//! the offending text (plain text, no colour), shared by the `experiments` CLI and the Python package.

use crate::Diagnostic;
use ariadne::{CharSet, Config, IndexType, Label, Report, ReportKind, Source};

/// Longest source excerpt shown; longer inputs are cut to a window around the error.
const WINDOW: usize = 100;

/// Renders every diagnostic of `err` against its source `src` (plain text, no colour).
pub fn render(src: &str, err: &crate::Error) -> String {
    let diags = err.diagnostics();
    if diags.is_empty() {
        return format!("error: {err}\n");
    }
    diags.iter().map(|d| render_one(src, d)).collect()
}

fn render_one(src: &str, d: &Diagnostic) -> String {
    // Show a window of the source around the span, so a 100 kB input gives a readable message.
    let (shown, offset) = window(src, d.span.start, d.span.end);
    let start = d.span.start.saturating_sub(offset).min(shown.len());
    let end = d.span.end.saturating_sub(offset).clamp(start, shown.len());
    // An empty span (end of input) still gets a caret: widen it to one column past the end.
    let (text, span) = if start == end {
        (format!("{shown} "), start..start + 1)
    } else {
        (shown.to_string(), start..end)
    };
    let id = "spec";
    let mut report = Report::build(ReportKind::Error, (id, span.clone()))
        .with_config(
            Config::default()
                .with_color(false)
                .with_char_set(CharSet::Ascii)
                .with_index_type(IndexType::Byte),
        )
        .with_message(&d.message)
        .with_label(Label::new((id, span)).with_message(&d.label));
    if let Some(help) = &d.help {
        report = report.with_help(help);
    }
    if offset > 0 || shown.len() < src.len() {
        report = report.with_note(format!(
            "input is {} bytes; showing bytes {}..{}",
            src.len(),
            offset,
            offset + shown.len()
        ));
    }
    let mut out = Vec::new();
    if report
        .finish()
        .write((id, Source::from(text.as_str())), &mut out)
        .is_err()
    {
        return format!(
            "error: {} (at bytes {}..{})\n",
            d.message, d.span.start, d.span.end
        );
    }
    let rendered = String::from_utf8_lossy(&out).into_owned();
    // ariadne counts the line and column inside the window it was shown; give those of the input.
    let (line, col) = line_col(src, d.span.start);
    let (wline, wcol) = line_col(&text, start);
    rendered.replacen(
        &format!("{id}:{wline}:{wcol}"),
        &format!("{id}:{line}:{col}"),
        1,
    )
}

/// The 1-based line and column (in characters) of byte `at` of `src`.
fn line_col(src: &str, at: usize) -> (usize, usize) {
    let mut at = at.min(src.len());
    while !src.is_char_boundary(at) {
        at -= 1;
    }
    let before = &src[..at];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (
        before.matches('\n').count() + 1,
        before[line_start..].chars().count() + 1,
    )
}

/// A window of at most about `WINDOW` bytes of `src` around `start..end`, on char boundaries and
/// within one line; returns the window and its byte offset in `src`.
fn window(src: &str, start: usize, end: usize) -> (&str, usize) {
    let start = start.min(src.len());
    let end = end.clamp(start, src.len());
    if src.len() <= WINDOW && !src.contains('\n') {
        return (src, 0);
    }
    let line_start = src[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = src[end..].find('\n').map_or(src.len(), |i| end + i);
    let mut lo = start.saturating_sub(WINDOW / 2).max(line_start);
    let mut hi = (end + WINDOW / 2).min(line_end).max(end);
    while !src.is_char_boundary(lo) {
        lo -= 1;
    }
    while !src.is_char_boundary(hi) {
        hi += 1;
    }
    (&src[lo..hi], lo)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn caret_under_the_offending_token() {
        let src = "o1 & & o2";
        let err = crate::parse(src).unwrap_err();
        let text = render(src, &err);
        assert!(text.contains("o1 & & o2"), "{text}");
        assert!(text.contains('^'), "{text}");
    }

    #[test]
    fn the_column_of_a_windowed_error_is_the_inputs() {
        let src = vec!["o1"; 1003].join(" & ");
        let err = crate::parse(&src).unwrap_err();
        let at = err.diagnostics()[0].span.start;
        let text = render(&src, &err);
        assert!(text.contains(&format!("spec:1:{}", at + 1)), "{text}");
        assert!(text.contains("chain of more than 1000"), "{text}");
        let src = format!("o1 &\n{}$", "o2 & ".repeat(40));
        let err = crate::parse(&src).unwrap_err();
        let text = render(&src, &err);
        assert!(text.contains("spec:2:201"), "{text}");
    }

    #[test]
    fn long_input_is_windowed() {
        let mut src = "o1 & ".repeat(20_000);
        src.push('$');
        let err = crate::parse(&src).unwrap_err();
        let text = render(&src, &err);
        assert!(text.len() < 2_000, "{}", text.len());
        assert!(text.contains('$'));
    }
}
