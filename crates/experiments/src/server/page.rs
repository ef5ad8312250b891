//! The playground's page, embedded in the binary (no build step): one HTML file, one ES module
//! drawing with SVG, one style sheet.

/// The embedded files: path, content type, contents.
const FILES: [(&str, &str, &str); 3] = [
    (
        "/",
        "text/html; charset=utf-8",
        include_str!("page/index.html"),
    ),
    (
        "/app.js",
        "text/javascript; charset=utf-8",
        include_str!("page/app.js"),
    ),
    (
        "/style.css",
        "text/css; charset=utf-8",
        include_str!("page/style.css"),
    ),
];

/// The paths of the embedded files.
pub fn paths() -> impl Iterator<Item = &'static str> {
    FILES.iter().map(|f| f.0)
}

/// The content type and contents of the file at `path`.
pub fn file(path: &str) -> Option<(&'static str, &'static str)> {
    FILES
        .iter()
        .find(|f| f.0 == path)
        .map(|&(_, kind, body)| (kind, body))
}
