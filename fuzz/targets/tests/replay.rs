//! Replays every committed corpus file (`fuzz/corpus/<target>/*`) through its target's body on stable, each
//! with a deadline, so that `cargo test --workspace` proves the corpora still pass their invariants and
//! nothing in them hangs. A failure names the target, the file and the broken invariant; reproduce it with
//! `cargo fuzz run <target> <file>` (see fuzz/README.md).
//!
//! Each input's largest single allocation is bounded too ([`MALLOC_LIMIT_MB`]): a damaged length that makes
//! a decoder reserve gigabytes passes on a machine that overcommits memory, and would kill one that does not.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

#[global_allocator]
static GLOBAL: rtd_alloc_count::CountingAllocator = rtd_alloc_count::CountingAllocator;

/// The largest single allocation one input may ask for, MiB: what `-malloc_limit_mb` makes libFuzzer enforce in
/// `.ci/run` and `fuzz/campaign.sh` (checked below). Far above what any target needs on a legal input
/// (rtd-log's largest, a decompressed chunk, is bounded at 64 MiB), far below what a damaged u32 length asks for.
/// Without it, a campaign's `-rss_limit_mb=4096` let through 4 GiB - 1 (the eight `mcap_reader` inputs of
/// `rtd_log::checked::strings` went unseen until a corpus minimization ran at libFuzzer's default 2048).
const MALLOC_LIMIT_MB: usize = 256;

/// Longest one input may take in this (debug) build before it counts as a hang. The slowest target
/// (`engine_commands`, up to 4200 simulated cycles) takes well under a second per input.
const DEADLINE: Duration = Duration::from_secs(30);

fn corpus_dir(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../corpus")
        .join(target)
}

/// Runs `f(data)` in a thread; `Err` with the panic message, with "hang" after [`DEADLINE`], or with the size
/// of an allocation beyond [`MALLOC_LIMIT_MB`].
fn run_bounded(f: fn(&[u8]), data: Vec<u8>) -> Result<Duration, String> {
    let (tx, rx) = mpsc::channel();
    let start = Instant::now();
    std::thread::spawn(move || {
        let (r, largest) = rtd_alloc_count::largest(|| std::panic::catch_unwind(|| f(&data)));
        let r = r.map_err(|e| {
            e.downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                .unwrap_or_else(|| "panic without a message".to_owned())
        });
        let r = r.and_then(|()| {
            if largest > MALLOC_LIMIT_MB << 20 {
                Err(format!(
                    "one allocation of {largest} bytes, over the {MALLOC_LIMIT_MB} MiB limit"
                ))
            } else {
                Ok(())
            }
        });
        let _ = tx.send(r);
    });
    match rx.recv_timeout(DEADLINE) {
        Ok(Ok(())) => Ok(start.elapsed()),
        Ok(Err(message)) => Err(message),
        Err(_) => Err(format!("no result within {DEADLINE:?}: hang")),
    }
}

#[test]
fn the_allocation_bound_is_installed_and_is_the_one_libfuzzer_enforces() {
    assert!(rtd_alloc_count::is_installed());
    let too_big: fn(&[u8]) = |_| {
        drop(std::hint::black_box(Vec::<u8>::with_capacity(
            (MALLOC_LIMIT_MB + 1) << 20,
        )))
    };
    let err = run_bounded(too_big, Vec::new()).expect_err("an allocation over the limit fails the input");
    assert!(err.contains("over the"), "{err}");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let flag = format!("-malloc_limit_mb={MALLOC_LIMIT_MB}");
    for script in [".ci/run", "fuzz/campaign.sh"] {
        let text = std::fs::read_to_string(root.join(script)).expect("read the script");
        assert!(text.contains(&flag), "{script} does not pass {flag} to libFuzzer");
    }
}

#[test]
fn every_corpus_file_passes_its_target() {
    let mut failures = Vec::new();
    for (name, f) in rtd_fuzz_targets::TARGETS {
        let dir = corpus_dir(name);
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("corpus of {name} at {}: {e}", dir.display()))
            .map(|e| e.expect("corpus entry").path())
            .collect();
        files.sort();
        assert!(!files.is_empty(), "the corpus of {name} is empty");
        let mut slowest = Duration::ZERO;
        for file in &files {
            let data = std::fs::read(file).expect("read a corpus file");
            match run_bounded(f, data) {
                Ok(t) => slowest = slowest.max(t),
                Err(message) => failures.push(format!("{name} {}: {message}", file.display())),
            }
        }
        println!("{name}: {} files, slowest {slowest:?}", files.len());
    }
    assert!(
        failures.is_empty(),
        "{} corpus file(s) fail:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn every_target_has_a_cargo_fuzz_binary_and_a_corpus() {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let manifest = std::fs::read_to_string(fuzz.join("Cargo.toml")).expect("fuzz/Cargo.toml");
    for (name, _) in rtd_fuzz_targets::TARGETS {
        let src = fuzz.join("fuzz_targets").join(format!("{name}.rs"));
        let body = std::fs::read_to_string(&src).unwrap_or_else(|e| panic!("{}: {e}", src.display()));
        assert!(
            body.contains("rtd_fuzz_targets::"),
            "{}: does not call the library",
            src.display()
        );
        assert!(
            manifest.contains(&format!("name = \"{name}\"")),
            "fuzz/Cargo.toml has no [[bin]] {name}"
        );
        assert!(corpus_dir(name).is_dir(), "no corpus directory for {name}");
    }
    let bins = std::fs::read_dir(fuzz.join("fuzz_targets"))
        .expect("fuzz_targets")
        .count();
    assert_eq!(
        bins,
        rtd_fuzz_targets::TARGETS.len(),
        "fuzz_targets/ and TARGETS list other targets"
    );
}
