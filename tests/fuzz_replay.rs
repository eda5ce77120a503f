//! Replays every kept fuzz input (`fuzz/corpus/<target>/*`) through the same
//! harness bodies the cargo-fuzz targets run (`crane_testkit::fuzz`), so plain
//! `cargo test` (and CI) checks the corpus without cargo-fuzz or nightly.
//! A file added under `fuzz/regressions/<target>/` (a crash the fuzzer found,
//! once fixed) is replayed too.

use crane_testkit::fuzz as harness;

use std::path::{Path, PathBuf};

fn inputs(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = rd
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    v
}

/// Run `body` on every kept input of `target`; how many there were.
fn replay(target: &str, body: harness::Body) -> usize {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut n = 0;
    for sub in ["corpus", "regressions"] {
        for path in inputs(&root.join(sub).join(target)) {
            let data = std::fs::read(&path).unwrap();
            let outcome = std::panic::catch_unwind(|| body(&data));
            assert!(outcome.is_ok(), "{target}: {} panicked", path.display());
            n += 1;
        }
    }
    n
}

#[test]
fn every_target_has_a_corpus() {
    for (name, _) in harness::TARGETS {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("fuzz/corpus")
            .join(name);
        assert!(
            inputs(&dir).len() >= 5,
            "fuzz/corpus/{name} has fewer than 5 inputs"
        );
    }
}

/// Every target of `harness::TARGETS` (frame, request, codec, config).
#[test]
fn every_target_replays_its_inputs_without_a_panic() {
    for &(name, body) in harness::TARGETS {
        assert!(replay(name, body) > 0, "{name}: no input replayed");
    }
}
