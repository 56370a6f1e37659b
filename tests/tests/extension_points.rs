//! The places `docs/architecture.md` says to edit when adding a fault or a command, checked: a forgotten place
//! fails here (the ones the compiler checks, exhaustive matches, are listed in the doc and not repeated here).
//!
//! - A fault bit (`rtd_ipc_types::FaultBits`) has a typed `Fault` that sets it (`rtd/src/engine/safety.rs`,
//!   `Fault::bit`) and a row in `docs/faults.md`.
//! - A command kind (`rtd_ipc_types::CommandKind`) has its row in the engine's command table
//!   (`rtd/src/engine/command.rs`, the one statement of what each command needs).
//!
//! What it does not do: check that the code behind a place is right (the engine's tests do).

use std::path::{Path, PathBuf};

use rtd_ipc_types::{CommandKind, FaultBits};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

fn read(path: &str) -> String {
    std::fs::read_to_string(workspace().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Every defined fault bit: (bit index, its kebab-case name).
fn fault_bits() -> Vec<(u32, String)> {
    (0..32)
        .filter(|i| FaultBits::all().contains(FaultBits::from_bits_retain(1 << i)))
        .map(|i| (i, FaultBits::from_bits_retain(1 << i).to_string()))
        .collect()
}

/// `resolver-feedback-lost` → `RESOLVER_FEEDBACK_LOST`, the constant's name in `FaultBits`.
fn constant_name(kebab: &str) -> String {
    kebab.replace('-', "_").to_uppercase()
}

/// What is missing for each fault bit, given the texts of `safety.rs` and `docs/faults.md`.
fn missing_fault_places(safety: &str, faults_md: &str) -> Vec<String> {
    let mut missing = Vec::new();
    for (i, name) in fault_bits() {
        let constant = format!("FaultBits::{}", constant_name(&name));
        if !safety.contains(&format!("=> {constant}")) {
            missing.push(format!(
                "{name}: no `Fault` sets {constant} in rtd/src/engine/safety.rs (Fault::bit)"
            ));
        }
        if !faults_md.contains(&format!("| {i} | `{name}` |")) {
            missing.push(format!("{name}: no row `| {i} | `{name}` |` in docs/faults.md"));
        }
    }
    missing
}

/// The command kinds without a row in the command table `table` (the text of `command.rs`).
fn missing_command_rows(table: &str) -> Vec<&'static str> {
    (0..=u8::MAX)
        .filter_map(|b| CommandKind::try_from(b).ok())
        .map(CommandKind::as_str)
        .filter(|name| !table.lines().any(|l| l.starts_with(&format!("//! | {name} "))))
        .collect()
}

#[test]
fn every_fault_bit_has_a_typed_fault_and_a_documented_row() {
    let bits = fault_bits();
    assert!(bits.len() >= 16, "only {} fault bits found: {bits:?}", bits.len());
    let missing = missing_fault_places(&read("rtd/src/engine/safety.rs"), &read("docs/faults.md"));
    assert!(missing.is_empty(), "a fault bit without its places: {missing:#?}");
}

#[test]
fn every_command_kind_has_its_row_in_the_engines_table() {
    let kinds = (0..=u8::MAX)
        .filter(|b| CommandKind::try_from(*b).is_ok())
        .count();
    assert!(kinds >= 10, "only {kinds} command kinds");
    let missing = missing_command_rows(&read("rtd/src/engine/command.rs"));
    assert!(
        missing.is_empty(),
        "command kinds without a row in rtd/src/engine/command.rs's table: {missing:?}"
    );
}

#[test]
fn the_checks_see_a_forgotten_place() {
    let safety = read("rtd/src/engine/safety.rs");
    let faults_md = read("docs/faults.md");
    let no_row = faults_md.replace("| 15 | `foreign-master` |", "| 15 | `someone-else` |");
    assert_eq!(missing_fault_places(&safety, &no_row).len(), 1);
    let no_fault = safety.replace("=> FaultBits::TIMING", "=> FaultBits::empty()");
    assert_eq!(missing_fault_places(&no_fault, &faults_md).len(), 1);
    let table = read("rtd/src/engine/command.rs").replace("//! | stream-claim ", "//! | claim ");
    assert_eq!(missing_command_rows(&table), vec!["stream-claim"]);
}
