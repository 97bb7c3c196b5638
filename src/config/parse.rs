//! Reading a boom file: TOML syntax, types and keys (with error locations,
//! [`super::locate`]), then the value checks ([`BoomSpec::validate`]); and
//! the embedded default boom.

use super::locate::{describe_path, line_col, locate, reword};
use super::schema::BoomSpec;
use crate::{Error, Result};
use serde::Deserialize;

/// Reads a boom file's text (interface.md "boom.toml") and validates it
/// ([`BoomSpec::validate`]). `file` names the source in messages.
///
/// Errors are [`Error::Input`] (exit code 2): TOML syntax errors carry the
/// line and column; wrong types, missing and unknown keys carry the line and
/// column and the key path (`link 3 "C": key ei: ...`).
pub fn parse_boom(text: &str, file: &str) -> Result<BoomSpec> {
    let spec = parse_boom_unvalidated(text, file)?;
    spec.validate(file)?;
    Ok(spec)
}

/// [`parse_boom`] without the validation: syntax, types and keys only.
pub fn parse_boom_unvalidated(text: &str, file: &str) -> Result<BoomSpec> {
    let table = toml::de::DeTable::parse(text).map_err(|e| {
        let (l, c) = e.span().map_or((1, 1), |s| line_col(text, s.start));
        Error::input(
            file,
            format!(
                "line {l}, column {c}: TOML syntax error: {}",
                e.message().trim()
            ),
        )
    })?;
    let de = toml::de::Deserializer::from(table.clone());
    <BoomSpec as Deserialize>::deserialize(de).map_err(|e| {
        let span = e.span();
        let mut path = span
            .as_ref()
            .map(|s| locate(table.get_ref(), s))
            .unwrap_or_default();
        let msg = reword(e.message(), &mut path);
        let mut where_ = String::new();
        if let Some(s) = &span {
            let (l, c) = line_col(text, s.start);
            where_ = format!("line {l}, column {c}: ");
        }
        let key = describe_path(table.get_ref(), &path);
        if key.is_empty() {
            Error::input(file, format!("{where_}{msg}"))
        } else {
            Error::input(file, format!("{where_}{key}: {msg}"))
        }
    })
}

/// Reads, parses and validates the boom file at `path` ([`parse_boom`]); the
/// file is named by its path in messages. A file that cannot be read is an
/// [`Error::Io`] (exit code 2).
pub fn load_boom(path: &std::path::Path) -> Result<BoomSpec> {
    let text = crate::io::read_regular_to_string(path)?;
    parse_boom(&text, &path.display().to_string())
}

/// The embedded default boom: a five-section, 42 m class concrete-pump boom
/// (`pump-42m5`), annotated with the source or estimate of every value.
pub const DEFAULT_BOOM_TOML: &str = include_str!("default_boom.toml");

/// The embedded default boom, parsed and validated.
pub fn default_boom() -> BoomSpec {
    // The embedded text is a constant of the program, not user input; the
    // unit test `default_boom_is_valid` keeps it valid.
    parse_boom(DEFAULT_BOOM_TOML, "<default boom>").expect("the embedded default boom is valid")
}

/// The annotated default boom text printed by `boomplan example-boom`.
pub fn annotated_example() -> &'static str {
    DEFAULT_BOOM_TOML
}
