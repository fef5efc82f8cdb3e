//! Replays every fuzz corpus and crash reproducer (`fuzz/corpus/<target>/`,
//! `fuzz/regressions/<target>/`) through the same target functions the libFuzzer binaries
//! run (`fuzz/src`, included here), so `cargo test` keeps every input the campaign found
//! interesting, and every bug it found, checked without libFuzzer or nightly.
//! See RELIABILITY.md for the campaign itself. A plain `cargo test` replays every
//! reproducer and an even sample of each corpus (see [`DEFAULT_CORPUS_SAMPLE`]).

#[allow(dead_code, unused_imports)]
#[path = "../../fuzz/src/lib.rs"]
mod targets;

use std::path::{Path, PathBuf};

/// Corpus files replayed per target in a plain `cargo test` (debug build, where one
/// simulation costs ~100x the fuzzing build): an even stride through the sorted corpus.
/// `PFC_FUZZ_FULL=1 cargo test --release --test fuzz_corpus` replays all of it.
const DEFAULT_CORPUS_SAMPLE: usize = 60;

fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.is_file())
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files
}

fn inputs(target: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz");
    let mut corpus = files_in(&root.join("corpus").join(target));
    if std::env::var_os("PFC_FUZZ_FULL").is_none() && corpus.len() > DEFAULT_CORPUS_SAMPLE {
        let stride = corpus.len().div_ceil(DEFAULT_CORPUS_SAMPLE);
        corpus = corpus.into_iter().step_by(stride).collect();
    }
    // Every crash reproducer, always.
    corpus.extend(files_in(&root.join("regressions").join(target)));
    corpus
}

fn replay(target: &str, run: fn(&[u8])) {
    let files = inputs(target);
    assert!(!files.is_empty(), "no corpus for fuzz target {target}");
    for f in &files {
        let data = std::fs::read(f).unwrap();
        if let Err(e) = std::panic::catch_unwind(|| run(&data)) {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
            panic!(
                "fuzz target {target} fails on {}: {}",
                f.display(),
                msg.unwrap_or_default()
            );
        }
    }
}

#[test]
fn epsilon_corpus() {
    replay("epsilon", targets::epsilon::run);
}

#[test]
fn exact_cones_corpus() {
    replay("exact_cones", targets::exact_cones::run);
}

#[test]
fn contact_wrenches_corpus() {
    replay("contact_wrenches", targets::contact_wrenches::run);
}

#[test]
fn object_mesh_corpus() {
    replay("object_mesh", targets::object_mesh::run);
}

#[test]
fn hand_model_corpus() {
    replay("hand_model", targets::hand_model::run);
}

#[test]
fn simulate_corpus() {
    replay("simulate", targets::simulate::run);
}

#[test]
fn error_model_corpus() {
    replay("error_model", targets::error_model::run);
}
