//! The workspace's shape, checked on every `cargo test` (issue 13's done-criteria):
//! - no non-test source file is over [`MAX_LINES`] lines (a file's inline `#[cfg(test)]` module at its end and
//!   files that are test modules themselves do not count);
//! - no two source files of a crate import each other, directly or in a loop. A file and its ancestor modules
//!   (`mod.rs`, `lib.rs`) are exempt from each other: a parent re-exports its children and a child may use what
//!   its parent defines. A name used through a parent's `pub use` counts as an import of the file that defines it.
//!
//! The reading is textual (`mod` declarations, `use` trees and `crate::`/`super::`/`self::` paths), which is
//! enough for this workspace's plain module layout (no `#[path]` tricks, no macros that declare modules). The
//! test also checks itself: a planted loop and a planted long file are found.
//!
//! What it does not do: look across crates (cargo forbids cycles there) or judge how a module is cut.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Longest non-test source file, lines.
const MAX_LINES: usize = 600;

/// The workspace root (this crate lives in `tests/`).
fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Every crate directory: a `Cargo.toml` with a `src/` beside it, outside `target/`, `.git` and the cargo-fuzz
/// project's own build.
fn crates(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if dir.join("Cargo.toml").is_file() && dir.join("src").is_dir() {
            out.push(dir.clone());
        }
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            if p.is_dir() && !name.starts_with('.') && name != "target" && name != "node_modules" {
                stack.push(p);
            }
        }
    }
    out.sort();
    out
}

/// One file of a crate's module tree.
#[derive(Debug, Default)]
struct ModFile {
    /// Module path from the crate root (`[]` for the root).
    path: Vec<String>,
    /// The root file of its tree (`lib.rs`, `main.rs`, a binary's or an example's).
    root: PathBuf,
    /// Declared as a test module (`#[cfg(test)] mod x;`).
    test: bool,
    /// Child modules declared in it with a file of their own: name → file.
    children: BTreeMap<String, PathBuf>,
    /// `pub use` re-exports: exported name → the path it comes from (segments, relative to this module).
    reexports: BTreeMap<String, Vec<String>>,
    /// The source up to its inline test module.
    code: String,
    /// Lines of `code`.
    lines: usize,
}

/// The source without comments and string contents (so that `// use crate::x` or a string does not count).
fn strip(source: &str) -> String {
    let mut out = String::with_capacity(source.len());
    let b = source.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                if b[i] == b'\n' {
                    out.push('\n');
                }
                i += 1;
            }
            i += 2;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                if b.get(i) == Some(&b'\n') {
                    out.push('\n');
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            out.push_str("' '");
            i += 3;
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

/// The code before the file's inline test module (`#[cfg(test)]` followed by `mod <name> {`).
fn before_inline_tests(code: &str) -> &str {
    let mut offset = 0;
    let lines: Vec<&str> = code.split_inclusive('\n').collect();
    for (i, line) in lines.iter().enumerate() {
        if line.trim() == "#[cfg(test)]" {
            let next = lines.get(i + 1).map_or("", |l| l.trim());
            if next.starts_with("mod ") && next.ends_with('{') {
                return &code[..offset];
            }
        }
        offset += line.len();
    }
    code
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// `mod name;` declarations of a file: (name, declared under `#[cfg(test)]`).
fn mod_decls(code: &str) -> Vec<(String, bool)> {
    let mut out = Vec::new();
    let mut test = false;
    for line in code.lines() {
        let t = line.trim();
        if t.starts_with("#[cfg(test)]") {
            test = true;
            continue;
        }
        let rest = t
            .strip_prefix("pub(crate) mod ")
            .or_else(|| t.strip_prefix("pub(super) mod "))
            .or_else(|| t.strip_prefix("pub mod "))
            .or_else(|| t.strip_prefix("mod "));
        if let Some(rest) = rest
            && let Some(name) = rest.strip_suffix(';')
            && name.chars().all(is_ident)
        {
            out.push((name.to_owned(), test));
        }
        if !t.starts_with("#[") {
            test = false;
        }
    }
    out
}

/// The `use` trees of a file, expanded into full paths (segments), with whether the `use` is a `pub use`.
fn use_paths(code: &str) -> Vec<(bool, Vec<String>)> {
    let mut out = Vec::new();
    let bytes = code.as_bytes();
    let mut i = 0;
    while let Some(pos) = code[i..].find("use ") {
        let start = i + pos;
        i = start + 4;
        if start > 0 && is_ident(bytes[start - 1] as char) {
            continue;
        }
        let line_start = code[..start].rfind('\n').map_or(0, |p| p + 1);
        let prefix = code[line_start..start].trim();
        if !(prefix.is_empty() || prefix.starts_with("pub")) {
            continue;
        }
        let Some(end) = code[i..].find(';') else { break };
        let tree: String = code[i..i + end].chars().filter(|c| !c.is_whitespace()).collect();
        let public = prefix.starts_with("pub");
        expand(&tree, &mut Vec::new(), &mut |p| out.push((public, p)));
        i += end;
    }
    out
}

/// Expands a `use` tree (`a::{b, c::{d, e}}`) into its leaf paths; `as` renames keep the original name.
fn expand(tree: &str, base: &mut Vec<String>, emit: &mut impl FnMut(Vec<String>)) {
    let tree = tree.trim_matches(',');
    if tree.is_empty() {
        return;
    }
    if let Some(open) = tree.find('{') {
        let head = &tree[..open];
        let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
        let added: Vec<String> = head
            .split("::")
            .filter(|s| !s.is_empty())
            .map(str::to_owned)
            .collect();
        let n = added.len();
        base.extend(added);
        let mut depth = 0;
        let mut from = 0;
        for (k, c) in inner.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    expand(&inner[from..k], base, emit);
                    from = k + 1;
                }
                _ => {}
            }
        }
        expand(&inner[from..], base, emit);
        base.truncate(base.len() - n);
    } else {
        let name = tree.split("as").next().unwrap_or(tree);
        let mut p = base.clone();
        p.extend(name.split("::").filter(|s| !s.is_empty()).map(str::to_owned));
        emit(p);
    }
}

/// Paths in code that start at `crate`, `super` or `self` (outside `use` lines too: `super::x::f()`).
fn code_paths(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for start_word in ["crate::", "super::", "self::"] {
        let mut i = 0;
        while let Some(pos) = code[i..].find(start_word) {
            let start = i + pos;
            i = start + start_word.len();
            if start > 0
                && (is_ident(code.as_bytes()[start - 1] as char) || code.as_bytes()[start - 1] == b':')
            {
                continue;
            }
            let rest = &code[start..];
            let end = rest
                .find(|c: char| !(is_ident(c) || c == ':'))
                .unwrap_or(rest.len());
            let segs: Vec<String> = rest[..end]
                .split("::")
                .filter(|s| !s.is_empty())
                .map(str::to_owned)
                .collect();
            out.push(segs);
        }
    }
    out
}

/// The code without its `pub use` statements (re-exports declare, they do not use).
fn without_reexports(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(pos) = rest.find("pub") {
        let after = &rest[pos..];
        let starts_word = !rest[..pos].ends_with(is_ident);
        match reexport_len(after) {
            Some(len) if starts_word => {
                out.push_str(&rest[..pos]);
                rest = &after[len..];
            }
            _ => {
                out.push_str(&rest[..pos + 3]);
                rest = &after[3..];
            }
        }
    }
    out.push_str(rest);
    out
}

/// The length of the `pub use …;` statement `text` starts with, if it starts with one.
fn reexport_len(text: &str) -> Option<usize> {
    let mut t = text.strip_prefix("pub")?;
    if let Some(vis) = t.strip_prefix('(') {
        t = &vis[vis.find(')')? + 1..];
    } else if !t.starts_with(char::is_whitespace) {
        return None;
    }
    if t.trim_start().starts_with("use ") {
        text.find(';').map(|end| end + 1)
    } else {
        None
    }
}

/// A crate's files by path, from each of its roots.
fn module_tree(krate: &Path) -> BTreeMap<PathBuf, ModFile> {
    let mut files = BTreeMap::new();
    let src = krate.join("src");
    let mut roots = Vec::new();
    for root in ["lib.rs", "main.rs"] {
        if src.join(root).is_file() {
            roots.push(src.join(root));
        }
    }
    for dir in ["src/bin", "examples", "benches"] {
        if let Ok(entries) = std::fs::read_dir(krate.join(dir)) {
            for e in entries.flatten() {
                let p = e.path();
                if p.extension().is_some_and(|x| x == "rs") {
                    roots.push(p);
                } else if p.join("main.rs").is_file() {
                    roots.push(p.join("main.rs"));
                }
            }
        }
    }
    for root in roots {
        let tree = root.clone();
        let mut stack = vec![(root, Vec::<String>::new(), false)];
        while let Some((file, path, test)) = stack.pop() {
            let Ok(source) = std::fs::read_to_string(&file) else {
                continue;
            };
            let stripped = strip(&source);
            let code = before_inline_tests(&stripped).to_owned();
            let dir = match file.file_name().and_then(|n| n.to_str()) {
                Some("lib.rs" | "main.rs" | "mod.rs") => file.parent().map(Path::to_path_buf),
                _ if path.is_empty() => file.parent().map(Path::to_path_buf),
                _ => Some(file.with_extension("")),
            }
            .unwrap_or_default();
            let mut m = ModFile {
                path: path.clone(),
                root: tree.clone(),
                test,
                lines: before_inline_tests(&source).lines().count(),
                ..ModFile::default()
            };
            for (name, test_decl) in mod_decls(&code) {
                let candidates = [dir.join(format!("{name}.rs")), dir.join(&name).join("mod.rs")];
                if let Some(child) = candidates.into_iter().find(|c| c.is_file()) {
                    m.children.insert(name.clone(), child.clone());
                    let mut p = path.clone();
                    p.push(name);
                    stack.push((child, p, test || test_decl));
                }
            }
            for (public, p) in use_paths(&code) {
                if public && let Some(last) = p.last() {
                    m.reexports.insert(last.clone(), p.clone());
                }
            }
            m.code = code;
            files.insert(file, m);
        }
    }
    files
}

/// The file that defines what `path` (from the module of `from`) names, following modules and `pub use`s.
fn resolve(
    files: &BTreeMap<PathBuf, ModFile>,
    from: &Path,
    path: &[String],
    depth: usize,
) -> Option<PathBuf> {
    let here = files.get(from)?;
    let mut module: Vec<String> = here.path.clone();
    let mut segs = path.iter().peekable();
    match segs.peek().map(|s| s.as_str()) {
        Some("crate") => {
            module.clear();
            segs.next();
        }
        Some("self") => {
            segs.next();
        }
        Some("super") => {
            while segs.peek().map(|s| s.as_str()) == Some("super") {
                module.pop();
                segs.next();
            }
        }
        _ => {
            // A path relative to this module: a child module or a local item.
        }
    }
    let file_of = |module: &[String]| -> Option<PathBuf> {
        files
            .iter()
            .find(|(_, m)| m.path == module && m.root == here.root)
            .map(|(f, _)| f.clone())
    };
    let mut current = file_of(&module)?;
    for seg in segs {
        let m = files.get(&current)?;
        if let Some(child) = m.children.get(seg) {
            current = child.clone();
            module.push(seg.clone());
            continue;
        }
        if depth < 8
            && let Some(source) = m.reexports.get(seg)
            && let Some(target) = resolve(files, &current, source, depth + 1)
        {
            return Some(target);
        }
        break;
    }
    Some(current)
}

/// Whether module path `a` is an ancestor of `b` or `b` of `a`.
fn related(a: &[String], b: &[String]) -> bool {
    a.starts_with(b) || b.starts_with(a)
}

/// The import edges between unrelated files of one crate.
fn edges(files: &BTreeMap<PathBuf, ModFile>) -> BTreeMap<PathBuf, BTreeSet<PathBuf>> {
    let mut out: BTreeMap<PathBuf, BTreeSet<PathBuf>> = BTreeMap::new();
    for (file, m) in files {
        if m.test {
            continue;
        }
        let mut paths: Vec<Vec<String>> = use_paths(&m.code)
            .into_iter()
            .filter(|(public, _)| !public)
            .map(|(_, p)| p)
            .collect();
        paths.extend(code_paths(&without_reexports(&m.code)));
        for p in paths {
            let Some(first) = p.first() else { continue };
            let relative =
                ["crate", "super", "self"].contains(&first.as_str()) || m.children.contains_key(first);
            if !relative {
                continue;
            }
            if let Some(target) = resolve(files, file, &p, 0)
                && &target != file
                && let Some(t) = files.get(&target)
                && !t.test
                && !related(&m.path, &t.path)
            {
                out.entry(file.clone()).or_default().insert(target);
            }
        }
    }
    out
}

/// Every loop of the graph, as the files on it (each loop once, from its smallest file).
fn loops(graph: &BTreeMap<PathBuf, BTreeSet<PathBuf>>) -> Vec<Vec<PathBuf>> {
    let mut found = BTreeSet::new();
    for start in graph.keys() {
        let mut stack = vec![(start.clone(), vec![start.clone()])];
        while let Some((node, trail)) = stack.pop() {
            for next in graph.get(&node).into_iter().flatten() {
                if next == start {
                    let mut l = trail.clone();
                    let min = l
                        .iter()
                        .enumerate()
                        .min_by_key(|(_, p)| (*p).clone())
                        .map_or(0, |(i, _)| i);
                    l.rotate_left(min);
                    found.insert(l);
                } else if !trail.contains(next) && trail.len() < 6 {
                    let mut t = trail.clone();
                    t.push(next.clone());
                    stack.push((next.clone(), t));
                }
            }
        }
    }
    found.into_iter().collect()
}

fn relative(root: &Path, p: &Path) -> String {
    p.strip_prefix(root).unwrap_or(p).display().to_string()
}

#[test]
fn no_source_file_is_over_the_limit() {
    let root = workspace();
    let mut long = Vec::new();
    for krate in crates(&root) {
        for (file, m) in module_tree(&krate) {
            if !m.test && m.lines > MAX_LINES {
                long.push(format!("{} ({} lines)", relative(&root, &file), m.lines));
            }
        }
    }
    assert!(
        long.is_empty(),
        "non-test source files over {MAX_LINES} lines (split them by reason to change): {long:#?}"
    );
}

#[test]
fn no_two_source_files_import_each_other() {
    let root = workspace();
    let mut all = Vec::new();
    let mut files_seen = 0;
    for krate in crates(&root) {
        let files = module_tree(&krate);
        files_seen += files.len();
        for l in loops(&edges(&files)) {
            all.push(
                l.iter()
                    .map(|p| relative(&root, p))
                    .collect::<Vec<_>>()
                    .join(" -> "),
            );
        }
    }
    assert!(
        files_seen > 200,
        "the walk found only {files_seen} files: is it reading the workspace?"
    );
    assert!(
        all.is_empty(),
        "source files that import each other (cut the loop): {all:#?}"
    );
}

#[test]
fn the_checks_find_a_planted_loop_and_a_long_file() {
    let dir = std::env::temp_dir().join(format!("rtd-structure-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("src/engine")).unwrap();
    std::fs::write(dir.join("Cargo.toml"), "[package]\nname = \"planted\"\n").unwrap();
    std::fs::write(dir.join("src/lib.rs"), "pub mod engine;\nmod other;\n").unwrap();
    std::fs::write(
        dir.join("src/engine/mod.rs"),
        "mod a;\nmod b;\npub use b::Thing;\n#[cfg(test)]\nmod tests;\n",
    )
    .unwrap();
    std::fs::write(dir.join("src/engine/a.rs"), "use super::Thing;\npub fn f() {}\n").unwrap();
    std::fs::write(
        dir.join("src/engine/b.rs"),
        "pub struct Thing;\nfn g() { super::a::f() }\n",
    )
    .unwrap();
    std::fs::write(dir.join("src/engine/tests.rs"), "use super::a::f;\n").unwrap();
    std::fs::write(
        dir.join("src/other.rs"),
        "// use crate::engine::Thing;\n".repeat(MAX_LINES + 1),
    )
    .unwrap();
    let files = module_tree(&dir);
    assert_eq!(files.len(), 6, "{:#?}", files.keys().collect::<Vec<_>>());
    let found = loops(&edges(&files));
    let names: Vec<Vec<String>> = found
        .iter()
        .map(|l| l.iter().map(|p| relative(&dir, p)).collect())
        .collect();
    assert_eq!(
        names,
        vec![vec!["src/engine/a.rs".to_owned(), "src/engine/b.rs".to_owned()]]
    );
    let long: Vec<usize> = files
        .values()
        .filter(|m| !m.test && m.lines > MAX_LINES)
        .map(|m| m.lines)
        .collect();
    assert_eq!(long, vec![MAX_LINES + 1]);
    assert!(
        files.values().any(|m| m.test),
        "the #[cfg(test)] module is a test file"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
