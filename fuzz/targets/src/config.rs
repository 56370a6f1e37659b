//! The configuration (`rtd::config`): parsing and validation never panic, every error names where it is
//! (a parse error its line and column, every violation a key path that exists in the file's schema and,
//! where the file has that array, an index within it), and every configuration that validates is one the
//! engine accepts. Hangs are bounded outside: libFuzzer's `-timeout`, and the replay test's per-input
//! deadline.
//!
//! Input: the TOML text (non-UTF-8 inputs are skipped: the daemon reads the file with `read_to_string`,
//! which refuses them before parsing).

use rtd::config::{Config, ConfigError, Mode, Violation};
use rtd::engine::Engine;

/// The top-level keys of a configuration file (`rtd::config::raw::RawConfig`).
const TOP_KEYS: [&str; 6] = ["period_us", "rx_window_us", "state_file", "rt", "bus", "joint"];

/// The fuzz target `config`.
pub fn config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let doc: Option<toml::Table> = text.parse().ok();
    for mode in [Mode::Hardware, Mode::Sim] {
        match Config::from_toml_str(text, mode) {
            Ok(cfg) => check_valid(&cfg),
            Err(ConfigError::Parse(message)) => {
                assert!(
                    message.contains("line ") || message.contains("missing field"),
                    "a parse error must say where (line and column) or which key is missing: {message:?}"
                );
            }
            Err(ConfigError::Invalid(violations)) => {
                assert!(!violations.is_empty(), "Invalid with no violation");
                let doc = doc
                    .as_ref()
                    .expect("a file that parses as a config parses as TOML");
                for v in &violations {
                    check_violation(v, doc);
                }
            }
            // Read and TimedOut come from from_file / from_file_in_time, which this target does not call.
            Err(e) => panic!("from_toml_str gave an error it cannot give: {e}"),
        }
    }
}

/// A valid configuration prints its summary, its engine settings pass the engine's validation again (the
/// rules are deterministic), and the engine builds from them.
fn check_valid(cfg: &Config) {
    let summary = cfg.to_string();
    assert!(!summary.is_empty(), "empty --check-config summary");
    if let Err(e) = cfg.engine_settings().settings().validate() {
        panic!("a configuration that validates breaks the engine's rules: {e}\n{summary}");
    }
    let engine = Engine::new(cfg.engine_settings());
    assert_eq!(engine.joint_count(), cfg.joints().len(), "{summary}");
}

/// One path segment: `name` or `name[index]`.
fn segment(s: &str) -> Option<(&str, Option<usize>)> {
    let (name, index) = match s.split_once('[') {
        Some((name, rest)) => (name, Some(rest.strip_suffix(']')?.parse().ok()?)),
        None => (s, None),
    };
    let ident = !name.is_empty() && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_');
    ident.then_some((name, index))
}

/// The violation names a key path of the schema; indices into arrays the file has are within them.
fn check_violation(v: &Violation, doc: &toml::Table) {
    assert!(!v.message.is_empty(), "{v}: no message");
    let segments: Option<Vec<_>> = v.key.split('.').map(segment).collect();
    let Some(segments) = segments else {
        panic!(
            "violation key {:?} is not a key path (name[i].name...): {v}",
            v.key
        );
    };
    let (first, _) = segments[0];
    assert!(
        TOP_KEYS.contains(&first),
        "violation key {:?} starts with no top-level key: {v}",
        v.key
    );
    let mut node = Some(toml::Value::Table(doc.clone()));
    for (name, index) in segments {
        let Some(toml::Value::Table(t)) = node else { return };
        node = t.get(name).cloned();
        if let (Some(i), Some(toml::Value::Array(a))) = (index, &node) {
            assert!(
                i < a.len(),
                "violation key {:?}: the file's {name} has {} entries: {v}",
                v.key,
                a.len()
            );
            node = a.get(i).cloned();
        }
    }
}
