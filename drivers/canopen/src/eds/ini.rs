//! The INI dialect of CiA 306 EDS files: `[section]` lines, `key=value` lines, `;` comments, section
//! and key names case-insensitive, whitespace around names and values ignored. A small parser of its
//! own rather than an INI crate: none is in the project's dependency lists, and EDS needs exactly this
//! much (no escapes, no multi-line values, no interpolation).

use std::collections::BTreeMap;

/// A parse error with its line (1-based).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {what}")]
pub struct IniError {
    /// The line.
    pub line: usize,
    /// What is wrong.
    pub what: &'static str,
}

/// Sections by lower-case name, each a map of lower-case key to value (a repeated key keeps the last).
pub type Sections = BTreeMap<String, BTreeMap<String, String>>;

/// Parse `text`.
///
/// # Errors
/// [`IniError`] for a line outside any section, a section header without `]`, or a line that is
/// neither a header, a key, a comment nor blank.
pub fn parse(text: &str) -> Result<Sections, IniError> {
    let mut sections = Sections::new();
    let mut current: Option<String> = None;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim().trim_start_matches('\u{feff}');
        let err = |what| IniError { line: i + 1, what };
        if line.is_empty() || line.starts_with(';') || line.starts_with('#') {
            continue;
        }
        if let Some(rest) = line.strip_prefix('[') {
            let name = rest
                .strip_suffix(']')
                .ok_or(err("a section header without its closing ]"))?;
            let name = name.trim().to_ascii_lowercase();
            sections.entry(name.clone()).or_default();
            current = Some(name);
            continue;
        }
        let (key, value) = line
            .split_once('=')
            .ok_or(err("not a [section], key=value or ; comment line"))?;
        let section = current.as_ref().ok_or(err("a key before the first [section]"))?;
        let value = value.split_once(';').map_or(value, |(v, _)| v);
        sections
            .entry(section.clone())
            .or_default()
            .insert(key.trim().to_ascii_lowercase(), value.trim().to_owned());
    }
    Ok(sections)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_keys_comments_and_errors() {
        let s =
            parse("; head\n[FileInfo]\nFileName = a.eds ; trailing\n\n[1000]\nDataType=0x0007\n").unwrap();
        assert_eq!(s["fileinfo"]["filename"], "a.eds");
        assert_eq!(s["1000"]["datatype"], "0x0007");
        assert_eq!(
            parse("x=1").unwrap_err(),
            IniError {
                line: 1,
                what: "a key before the first [section]"
            }
        );
        assert_eq!(parse("[a\n").unwrap_err().line, 1);
        assert_eq!(parse("[a]\nnonsense\n").unwrap_err().line, 2);
    }
}
