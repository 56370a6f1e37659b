//! "Every number exists once" (issue 13): the paper's joint parameters (J, k_t, k_b) and the coefficients of
//! its controller K_r are written in exactly one place of the workspace's non-test Rust sources
//! (`rtd-model`'s `JointParams::paper_nominal`, `rtd-control`'s `TransferFunction::paper_kr`). A second copy
//! anywhere (a settings default, a tool, an example) fails this test, which names both places.
//!
//! What counts as source: every `.rs` file outside `target/`, test directories (`tests/`, `benches/`) and test
//! files (`tests.rs`, `*_tests.rs`), with comments and `#[cfg(test)]` modules removed: docs and tests may
//! quote the numbers. Shipped configuration files (`config/*.toml`) are data, pinned to the engine's default
//! by `rtd`'s `the_shipped_sim_config_matches_the_engine_default`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The distinctive literals: K_r's numerator and denominator, then J, k_t and k_b.
const PAPER_LITERALS: &[&str] = &[
    "173.7", "362.6", "95.88", "61.22", "2430.0", "2.414", "9.6e-6", "0.132", "2e-5",
];

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_owned()
}

/// The non-test Rust sources under `root`.
fn sources(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut dirs = vec![root.to_owned()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if path.is_dir() {
                let skip = name.starts_with('.')
                    || ["target", "tests", "benches", "corpus"].contains(&name.as_str());
                if !skip {
                    dirs.push(path);
                }
            } else if name.ends_with(".rs") && name != "tests.rs" && !name.ends_with("_tests.rs") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// `text` without comments and `#[cfg(test)]` items, as (line number, code) pairs.
fn code_lines(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut lines = text.lines().enumerate();
    while let Some((i, line)) = lines.next() {
        if line.trim_start().starts_with("#[cfg(test)]") {
            // Skip the attributed item: up to its `;`, or through its balanced braces.
            let mut depth = 0i32;
            let mut opened = false;
            for (_, l) in lines.by_ref() {
                depth += l.matches('{').count() as i32 - l.matches('}').count() as i32;
                opened |= l.contains('{');
                if (opened && depth <= 0) || (!opened && l.trim_end().ends_with(';')) {
                    break;
                }
            }
            continue;
        }
        let code = line.find("//").map_or(line, |at| &line[..at]);
        out.push((i + 1, code.to_owned()));
    }
    out
}

/// Whether `lit` occurs in `code` as a whole number literal (not inside a longer one: `2e-5` is not in `2e-50`).
fn has_literal(code: &str, lit: &str) -> bool {
    let number_char = |c: char| c.is_ascii_alphanumeric() || c == '.' || c == '_';
    code.match_indices(lit).any(|(at, _)| {
        let before = code[..at].chars().next_back();
        let after = code[at + lit.len()..].chars().next();
        !before.is_some_and(number_char) && !after.is_some_and(number_char)
    })
}

/// Each literal's places (`path:line`) in the sources under `root`.
fn places(root: &Path) -> BTreeMap<&'static str, Vec<String>> {
    let mut found: BTreeMap<&'static str, Vec<String>> =
        PAPER_LITERALS.iter().map(|l| (*l, Vec::new())).collect();
    for path in sources(root) {
        let text = std::fs::read_to_string(&path).unwrap();
        for (line, code) in code_lines(&text) {
            for lit in PAPER_LITERALS {
                if has_literal(&code, lit) {
                    let shown = path.strip_prefix(root).unwrap_or(&path).display();
                    found.get_mut(lit).unwrap().push(format!("{shown}:{line}"));
                }
            }
        }
    }
    found
}

/// The literals not found exactly once, with their places.
fn not_once(found: &BTreeMap<&'static str, Vec<String>>) -> Vec<String> {
    found
        .iter()
        .filter(|(_, at)| at.len() != 1)
        .map(|(lit, at)| format!("{lit} appears {} times: {at:?}", at.len()))
        .collect()
}

#[test]
fn the_papers_parameters_and_kr_are_written_once() {
    let root = workspace_root();
    let found = places(&root);
    let wrong = not_once(&found);
    assert!(
        wrong.is_empty(),
        "each of the paper's numbers must be written once in the non-test sources (use rtd-model's \
         JointParams::paper_nominal and rtd-control's TransferFunction::paper_kr):\n{}",
        wrong.join("\n")
    );
    // The one place is the owner's.
    assert!(found["173.7"][0].starts_with("control/src/tf.rs"), "{found:?}");
    assert!(found["9.6e-6"][0].starts_with("model/src/params.rs"), "{found:?}");
}

/// The check can fail: a tree with a planted twin is reported, while copies in comments, docs and test
/// modules are not.
#[test]
fn a_planted_twin_is_found() {
    let dir = std::env::temp_dir().join(format!("rtd-one-source-{}", std::process::id()));
    let src = dir.join("crate/src");
    std::fs::create_dir_all(&src).unwrap();
    let owner = "pub fn paper() -> [f64; 9] {\n    [173.7, 362.6, 95.88, 61.22, 2430.0, 2.414, 9.6e-6, 0.132, 2e-5]\n}\n";
    std::fs::write(src.join("owner.rs"), owner).unwrap();
    let quiet = "//! K_r = 173.7 s² ...\n/// 0.132 N·m/A\nconst X: f64 = 2e-50; // 2e-5\n\
                 #[cfg(test)]\nmod tests {\n    const K: f64 = 173.7;\n    fn f() { let _ = { 0.132 }; }\n}\n";
    std::fs::write(src.join("quiet.rs"), quiet).unwrap();
    assert!(not_once(&places(&dir)).is_empty(), "{:?}", places(&dir));
    std::fs::write(src.join("twin.rs"), "pub const J: f64 = 9.6e-6;\n").unwrap();
    let wrong = not_once(&places(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(wrong.len(), 1, "{wrong:?}");
    assert!(
        wrong[0].starts_with("9.6e-6 appears 2 times") && wrong[0].contains("twin.rs:1"),
        "{wrong:?}"
    );
}
