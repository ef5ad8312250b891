//! The crate's error type: every source-level problem is a [`Diagnostic`] with a byte span.

use std::fmt;
use std::ops::Range;

/// One problem found in a specification's source text.
///
/// `span` is a byte range into the source that was parsed (or, for [`crate::Vocab::encode_spec`],
/// into the spec's canonical text). `label` is a short note to print under the span, `help` an
/// optional suggestion.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// What is wrong, as one sentence (no trailing period).
    pub message: String,
    /// Byte range of the offending text (empty ranges point between two bytes, e.g. at the end).
    pub span: Range<usize>,
    /// Short text for the caret under the span.
    pub label: String,
    /// A suggestion, where there is a useful one.
    pub help: Option<String>,
}

impl Diagnostic {
    /// A diagnostic without help.
    pub fn new(message: impl Into<String>, span: Range<usize>, label: impl Into<String>) -> Self {
        Diagnostic {
            message: message.into(),
            span,
            label: label.into(),
            help: None,
        }
    }

    /// The same diagnostic with a help line.
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} (bytes {}..{}: {})",
            self.message, self.span.start, self.span.end, self.label
        )?;
        if let Some(help) = &self.help {
            write!(f, "; help: {help}")?;
        }
        Ok(())
    }
}

fn summary(diagnostics: &[Diagnostic]) -> String {
    match diagnostics {
        [] => "invalid specification".to_string(),
        [d] => d.to_string(),
        [d, rest @ ..] => format!(
            "{d} (and {} more error{})",
            rest.len(),
            if rest.len() == 1 { "" } else { "s" }
        ),
    }
}

/// Errors of the spec language.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Error {
    /// The source text is not a valid specification (lexing, parsing or validation).
    /// Holds at least one diagnostic, in source order.
    #[error("{}", summary(.0))]
    Syntax(Vec<Diagnostic>),
    /// The specification is valid but a [`crate::Vocab`] cannot encode it (an objective beyond
    /// the vocabulary's maximum).
    #[error("cannot encode: {}", summary(.0))]
    Unencodable(Vec<Diagnostic>),
}

impl Error {
    /// All diagnostics of this error, with byte spans (never empty for errors made by this crate).
    pub fn diagnostics(&self) -> &[Diagnostic] {
        match self {
            Error::Syntax(d) | Error::Unencodable(d) => d,
        }
    }

    /// All diagnostics rendered with [`Diagnostic::render`] against `src`, one after another.
    pub fn render(&self, src: &str) -> String {
        self.diagnostics()
            .iter()
            .map(|d| d.render(src))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

impl Diagnostic {
    /// A plain-text rendering: the message, the source line with a caret under the span, the
    /// label and the help (for terminals without a diagnostics library; `src` must be the text
    /// the span refers to).
    pub fn render(&self, src: &str) -> String {
        let start = self.span.start.min(src.len());
        let end = self.span.end.clamp(start, src.len());
        let line_start = src[..start].rfind('\n').map_or(0, |i| i + 1);
        let line_end = src[start..].find('\n').map_or(src.len(), |i| start + i);
        let line_no = src[..start].matches('\n').count() + 1;
        let line = &src[line_start..line_end];
        let col = src[line_start..start].chars().count();
        let width = src[start..end.min(line_end)].chars().count().max(1);
        let pad = " ".repeat(line_no.to_string().len());
        let mut out = format!("error: {}\n{pad} |\n{line_no} | {line}\n", self.message);
        out.push_str(&format!(
            "{pad} | {}{} {}\n",
            " ".repeat(col),
            "^".repeat(width),
            self.label
        ));
        if let Some(help) = &self.help {
            out.push_str(&format!("{pad} = help: {help}\n"));
        }
        out
    }
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use crate::parse;

    #[test]
    fn render_points_at_the_span() {
        let src = "o1 &\n ¬o2 o3";
        let e = parse(src).unwrap_err();
        assert_eq!(
            e.render(src),
            "error: missing operator between `o2` and `o3`\n  |\n2 |  ¬o2 o3\n  |      ^^ expected `&` or `|` before this\n  = help: join specifications with `&` (and) or `|` (or)\n"
        );
        let e = parse("").unwrap_err();
        assert!(e.render("").contains("1 | \n  | ^ nothing to parse"));
    }
}
