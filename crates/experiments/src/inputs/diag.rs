//! Rendering of spec-language errors (caret diagnostics): the renderer lives in `spec_lang::render`
//! so that the Python package prints the same text as this CLI.

pub use spec_lang::render::render;
