//! The shipped documents and config stay true to the code:
//! - the register table in docs/PLC.md is exactly `crane-planner map --format
//!   markdown` for deploy/config.toml (regenerate with
//!   `UPDATE_DOCS=1 cargo test --test docs_register_table`);
//! - docs/PLC.md's tables of commands, command results, stages, fault codes
//!   and status bits are exactly `crane_core::contract::docs::tables()`
//!   (same regeneration);
//! - deploy/config.toml is valid, lists every config key and comments each one.

use std::path::{Path, PathBuf};
use std::process::Command;

const BEGIN: &str = "<!-- register-map:begin -->";
const END: &str = "<!-- register-map:end -->";

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn planner(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_crane-planner"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run crane-planner");
    assert!(
        out.status.success(),
        "crane-planner {args:?} failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// The text strictly between the markers, and the byte range it occupies.
fn marked_section<'a>(doc: &'a str, begin: &str, end: &str) -> (std::ops::Range<usize>, &'a str) {
    let b = doc
        .find(begin)
        .unwrap_or_else(|| panic!("document lacks {begin}"));
    let start = b + begin.len();
    let len = doc
        .get(start..)
        .and_then(|rest| rest.find(end))
        .unwrap_or_else(|| panic!("document lacks {end} after {begin}"));
    let range = start..start + len;
    (range.clone(), &doc[range])
}

/// Compare (or with `UPDATE_DOCS=1` rewrite) the marked table of one document.
fn check_marked_table(rel: &str) {
    let generated = planner(&[
        "map",
        "--config",
        "deploy/config.toml",
        "--format",
        "markdown",
    ]);
    assert!(
        generated.contains("| `plc.heartbeat` |"),
        "unexpected map output:\n{generated}"
    );
    check_marked(rel, BEGIN, END, &generated, "register table");
}

/// Compare (or with `UPDATE_DOCS=1` rewrite) the text between `begin` and
/// `end` in `rel` with `generated`.
fn check_marked(rel: &str, begin: &str, end: &str, generated: &str, what: &str) {
    let path = repo(rel);
    let doc = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("read {rel}: {e}"));
    let (range, committed) = marked_section(&doc, begin, end);
    let wanted = format!("\n{}\n", generated.trim_end());

    if std::env::var_os("UPDATE_DOCS").is_some_and(|v| v == "1") {
        if committed != wanted {
            let mut new_doc = doc.clone();
            new_doc.replace_range(range, &wanted);
            std::fs::write(&path, new_doc).unwrap_or_else(|e| panic!("write {rel}: {e}"));
            eprintln!("{rel}: {what} regenerated");
        }
        return;
    }
    assert!(
        committed == wanted,
        "{rel}'s {what} differs from the code.\n\
         Regenerate it with: UPDATE_DOCS=1 cargo test --test docs_register_table\n\
         --- committed\n{committed}\n--- generated\n{wanted}"
    );
}

/// One test for every table of docs/PLC.md, so that `UPDATE_DOCS=1` never
/// has two processes rewriting the file at once.
#[test]
fn plc_md_register_table_and_contract_tables_match_the_code() {
    check_marked_table("docs/PLC.md");
    for (name, table) in crane_core::contract::docs::tables() {
        check_marked(
            "docs/PLC.md",
            &format!("<!-- contract:{name}:begin -->"),
            &format!("<!-- contract:{name}:end -->"),
            &table,
            &format!("{name} table"),
        );
    }
}

#[test]
fn readme_register_table_matches_crane_planner_map() {
    check_marked_table("README.md");
}

#[test]
fn plc_md_table_is_also_the_embedded_default_map() {
    // The guide documents one map; the shipped config must not move a register
    // away from where the embedded default (and crane-sim) put it.
    let default_map = planner(&["map", "--format", "csv"]);
    let deploy_map = planner(&["map", "--config", "deploy/config.toml", "--format", "csv"]);
    assert_eq!(
        default_map, deploy_map,
        "deploy/config.toml changes the register layout; docs/PLC.md would describe only one of them"
    );
}

#[test]
fn deploy_config_passes_check_config() {
    let out = Command::new(env!("CARGO_BIN_EXE_crane-planner"))
        .args(["check-config", "deploy/config.toml"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run crane-planner check-config");
    assert_eq!(
        out.status.code(),
        Some(0),
        "check-config deploy/config.toml:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Dotted key paths of every leaf value (arrays count as leaves).
fn key_paths(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
    for (k, v) in table {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) if !t.is_empty() => key_paths(&path, t, out),
            _ => out.push(path),
        }
    }
}

/// `axes.bridge.v_max` and `axes.trolley.v_max` are the same key.
fn generic(path: &str) -> String {
    let mut parts: Vec<&str> = path.split('.').collect();
    if parts.first() == Some(&"axes") && parts.len() > 2 {
        parts[1] = "<axis>";
    }
    parts.join(".")
}

#[test]
fn deploy_config_lists_every_key_of_the_embedded_default() {
    let read = |p: &str| -> toml::Table {
        let text = std::fs::read_to_string(repo(p)).unwrap_or_else(|e| panic!("read {p}: {e}"));
        text.parse()
            .unwrap_or_else(|e| panic!("{p} is not TOML: {e}"))
    };
    let mut default_keys = Vec::new();
    key_paths("", &read("core/src/config/default.toml"), &mut default_keys);
    let mut deploy_keys = Vec::new();
    key_paths("", &read("deploy/config.toml"), &mut deploy_keys);
    let deploy: std::collections::BTreeSet<String> =
        deploy_keys.iter().map(|k| generic(k)).collect();

    // writers has no default line (it defaults to clients); addresses is an empty table.
    let mut wanted: std::collections::BTreeSet<String> =
        default_keys.iter().map(|k| generic(k)).collect();
    wanted.insert("server.writers".into());
    let missing: Vec<&String> = wanted.difference(&deploy).collect();
    assert!(
        missing.is_empty(),
        "deploy/config.toml lacks keys: {missing:?}"
    );
    // Every axis lists every axis key (no silent default on one axis only).
    for axis in ["bridge", "trolley"] {
        for k in wanted.iter().filter(|k| k.starts_with("axes.<axis>.")) {
            let concrete = k.replace("<axis>", axis);
            assert!(
                deploy_keys.contains(&concrete),
                "deploy/config.toml lacks {concrete}"
            );
        }
    }
}

#[test]
fn every_key_in_deploy_config_carries_a_comment() {
    let text =
        std::fs::read_to_string(repo("deploy/config.toml")).expect("read deploy/config.toml");
    let mut previous = "";
    let mut bare = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let t = line.trim();
        let is_key = !t.is_empty() && !t.starts_with('#') && !t.starts_with('[') && t.contains('=');
        if is_key && !t.contains(" # ") && !previous.starts_with('#') {
            bare.push(format!("line {}: {t}", n + 1));
        }
        if !t.is_empty() {
            previous = t;
        }
    }
    assert!(
        bare.is_empty(),
        "keys without a comment (say the unit and the meaning):\n{}",
        bare.join("\n")
    );
}
