//! No dependency circles between the modules of the workspace's crates.
//!
//! A circle (a → b → a) means neither module can be read, tested or moved
//! without the other: the place to cut is where one of them reaches for an
//! item that belongs to a third, smaller module. This check reads the
//! sources (std only, no rustc, no cargo-modules) and fails on any circle
//! that is not listed in [`KNOWN_CIRCLES`].
//!
//! # The graph
//! - **Crates**: the roots in [`ROOTS`] (crane-core, the crane-planner library
//!   and binary, the crane-sim library and binary, the crane-testkit library). Edges between crates are
//!   not followed: cargo already forbids a circle between crates.
//! - **Nodes** are modules: a crate root, a file module (`mod x;` found at
//!   `x.rs`, `x/mod.rs` or its `path` attribute) or an inline `mod x { … }`.
//! - **Edge A → B** when code in A names an item of B: a `use` leaf (`pub use`
//!   and globs included) or a path in the code (`crate::…`, `super::…`,
//!   `self::…`, `$crate::…`, or one starting with a name in scope). Paths are
//!   resolved the way rustc does it for these cases: through child modules,
//!   imports and re-exports, so `super::BrakingFit`, re-exported by
//!   `planner::learn` from its child `braking`, is an edge to
//!   `planner::learn::braking`, its owner. A lone name counts only where a
//!   glob (`use super::*`) may have brought it in. A name that no module
//!   defines or imports is taken as an item of the module the path reached.
//! - **Left out**: test code (`#[cfg(test)]` modules and items, files ending
//!   in `_tests.rs`), comments (so intra-doc links are no edges), string
//!   literals, attributes, and paths into other crates or std. A module
//!   compiled for other crates' tests (`crane_core::test_support`, behind a
//!   feature) is library code and is in.
//! - **Circles are looked for among siblings**: for each module, its children
//!   form a graph in which each child stands for its whole subtree (an edge
//!   from `a::x::y` to `a::z` is the edge `x → z` among the children of `a`).
//!   An edge between a module and one of its ancestors is not between
//!   siblings: a child naming its parent's own items (or a parent naming its
//!   children's) is not a circle. A circle is a strongly connected component
//!   of two or more children.
//!
//! The failure message prints, for each circle, one cycle and every edge
//! inside the circle with the file:line of the references behind it, so the
//! developer sees what to cut. Nothing escapes the check unseen: every `.rs`
//! file under the roots' folders must be read as a module or be test code,
//! every workspace member must have a root here, and a `mod x;` without its
//! file fails.
//!
//! Develop without cargo:
//! `CARGO_MANIFEST_DIR=$PWD rustc --edition 2021 --test tests/module_graph/main.rs -o /tmp/mg && /tmp/mg`

mod graph;
mod lex;
mod tree;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use graph::circles;
use tree::Tree;

/// The crate roots (name as other crates write it, root file relative to the
/// workspace).
const ROOTS: &[(&str, &str)] = &[
    ("crane_core", "core/src/lib.rs"),
    ("crane_planner", "src/lib.rs"),
    ("crane_planner_bin", "src/main.rs"),
    ("crane_sim", "sim/src/lib.rs"),
    ("crane_sim_bin", "sim/main.rs"),
    ("crane_testkit", "testkit/src/lib.rs"),
];

/// Folders whose `.rs` files must all be modules of a root or test code,
/// with the subfolders that hold other targets (integration tests, benches).
const SCANNED: &[(&str, &[&str])] = &[
    ("core/src", &[]),
    ("src", &[]),
    ("sim", &["tests", "benches", "examples"]),
    ("testkit/src", &[]),
];

/// Circles being removed, each entry the members of one circle, sorted; none
/// today. The check fails on a circle not listed here and on an entry that no
/// longer matches a circle (fixed, grown or shrunk), so the list cannot rot.
const KNOWN_CIRCLES: &[&[&str]] = &[];

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Reads the workspace's crates.
fn read_workspace(read: &dyn Fn(&Path) -> Option<String>) -> Tree<'_> {
    let mut tree = Tree::new(read);
    for (name, root) in ROOTS {
        tree.add_crate(name, Path::new(root));
    }
    tree
}

fn read_real(path: &Path) -> Option<String> {
    std::fs::read_to_string(workspace().join(path)).ok()
}

#[test]
fn no_dependency_circle_beyond_the_known_ones() {
    let tree = read_workspace(&read_real);
    assert!(
        tree.missing.is_empty(),
        "modules without a file:\n{}",
        tree.missing.join("\n")
    );
    let found = circles(&tree);
    let problems = unexpected(&found, KNOWN_CIRCLES);
    let listed: String = found.iter().map(|c| c.report.clone()).collect();
    assert!(
        problems.is_empty(),
        "{problems}\nall circles found:\n{listed}"
    );
}

/// What differs between the circles found and the known ones: a circle not
/// listed, or an entry that matches no circle (empty when they agree).
fn unexpected(found: &[graph::Circle], known: &[&[&str]]) -> String {
    let known: BTreeSet<Vec<String>> = known
        .iter()
        .map(|c| {
            let mut v: Vec<String> = c.iter().map(|s| s.to_string()).collect();
            v.sort();
            v
        })
        .collect();
    let mut problems = String::new();
    for circle in found {
        if !known.contains(&circle.members) {
            problems += &format!("NEW {}\n", circle.report);
        }
    }
    for entry in &known {
        if !found.iter().any(|c| &c.members == entry) {
            problems += &format!(
                "KNOWN_CIRCLES lists [{}], which is no longer a circle as listed: remove or update the entry\n",
                entry.join(", ")
            );
        }
    }
    problems
}

#[test]
fn every_source_file_is_a_module_or_test_code() {
    let tree = read_workspace(&read_real);
    let mut orphans = Vec::new();
    for (dir, skip) in SCANNED {
        let mut files = Vec::new();
        rs_files(&workspace(), Path::new(dir), skip, &mut files);
        for f in files {
            let is_test = tree.test_files.iter().any(|t| f.starts_with(t));
            if !tree.files.contains(&f) && !is_test {
                orphans.push(f.display().to_string());
            }
        }
    }
    assert!(
        orphans.is_empty(),
        "files no crate root reaches (the module graph would miss them):\n{}",
        orphans.join("\n")
    );
}

/// A crate added to the workspace is read too, or this fails: each member of
/// the root `Cargo.toml` has a root in [`ROOTS`].
#[test]
fn every_workspace_member_has_a_root() {
    let manifest = std::fs::read_to_string(workspace().join("Cargo.toml")).expect("Cargo.toml");
    let members = string_list(&manifest, "members");
    assert!(!members.is_empty(), "no `members = [...]` in Cargo.toml");
    let dir = |m: &str| {
        if m == "." {
            String::new()
        } else {
            format!("{m}/")
        }
    };
    for m in &members {
        let own = dir(m);
        let others: Vec<String> = members.iter().filter(|o| *o != m).map(|o| dir(o)).collect();
        let covered = ROOTS.iter().any(|(_, root)| {
            root.starts_with(&own) && !others.iter().any(|o| !o.is_empty() && root.starts_with(o))
        });
        assert!(covered, "workspace member `{m}` has no crate root in ROOTS (tests/module_graph/main.rs): add it");
    }
}

/// The strings of `key = [ "a", "b" ]` in a TOML text (the list may span lines).
fn string_list(toml: &str, key: &str) -> Vec<String> {
    let Some(start) = toml
        .lines()
        .position(|l| l.trim_start().starts_with(&format!("{key} =")))
    else {
        return Vec::new();
    };
    let rest: String = toml.lines().skip(start).collect::<Vec<_>>().join("\n");
    let list = rest
        .split_once('[')
        .map_or("", |(_, r)| r.split(']').next().unwrap_or(""));
    list.split('"')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// The `.rs` files under `base/dir`, as paths relative to `base`.
fn rs_files(base: &Path, dir: &Path, skip: &[&str], out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(base.join(dir)) else {
        return;
    };
    for entry in entries.flatten() {
        let rel = dir.join(entry.file_name());
        if entry.path().is_dir() {
            if !skip.iter().any(|s| dir.join(s) == rel) {
                rs_files(base, &rel, &[], out);
            }
        } else if rel.extension().is_some_and(|e| e == "rs") {
            out.push(rel);
        }
    }
}

/// The circles of crate `k`, whose files `spec` gives as `== path` lines
/// each followed by the file's text (root `lib.rs`).
fn circles_in(spec: &str) -> Vec<graph::Circle> {
    let mut files = std::collections::BTreeMap::<PathBuf, String>::new();
    let mut current = None;
    for line in spec.lines() {
        if let Some(path) = line.strip_prefix("== ") {
            current = Some(PathBuf::from(path));
        } else if let Some(path) = &current {
            let text = files.entry(path.clone()).or_default();
            text.push_str(line);
            text.push('\n');
        }
    }
    let read = move |p: &Path| files.get(p).cloned();
    let mut tree = Tree::new(&read);
    tree.add_crate("k", Path::new("lib.rs"));
    assert!(tree.missing.is_empty(), "{:?}", tree.missing);
    circles(&tree)
}

/// The members of each circle in `spec`.
fn members(spec: &str) -> Vec<Vec<String>> {
    circles_in(spec).into_iter().map(|c| c.members).collect()
}

fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

#[test]
fn a_circle_between_two_files_is_found_with_its_lines() {
    let spec = "
== lib.rs
mod a;
mod b;
== a.rs
use crate::b::B;
pub struct A;
== b.rs
pub struct B;
fn f() -> super::a::A { todo() }
";
    let found = circles_in(spec);
    assert_eq!(found.len(), 1);
    assert_eq!(found[0].members, names(&["k::a", "k::b"]));
    let report = &found[0].report;
    assert!(report.contains("a → b  a.rs:1"), "{report}");
    assert!(report.contains("b → a  b.rs:2"), "{report}");
}

#[test]
fn a_dag_passes_and_a_child_may_name_its_parent() {
    let spec = "
== lib.rs
mod a; mod b; mod c;
pub struct Root;
== a.rs
use crate::{b::B, c::C, Root};
== b.rs
use crate::c::C;
pub struct B;
mod inner;
== b/inner.rs
use super::B;
use super::super::Root;
== c.rs
pub struct C;
fn f() { let _ = crate::Root; }
";
    assert!(members(spec).is_empty());
}

#[test]
fn a_re_export_leads_to_the_owner_and_subtrees_fold_into_their_child() {
    // `super::Fit` in `profile` is the root's re-export of `learn::Fit`, itself
    // `learn::braking::Fit`; `learn::braking` names `profile`: learn ↔ profile
    // among the root's children.
    let spec = "
== lib.rs
pub mod learn;
pub mod profile;
pub use learn::Fit;
== learn/mod.rs
mod braking;
pub use braking::Fit;
== learn/braking.rs
pub struct Fit(crate::profile::Segment);
== profile.rs
pub struct Segment;
use super::Fit as F;
";
    assert_eq!(members(spec), vec![names(&["k::learn", "k::profile"])]);
    // profile's own item re-exported by the parent: naming it is no edge out.
    let spec = "
== lib.rs
pub mod learn;
pub mod profile;
pub use profile::Segment;
== learn.rs
use crate::Segment;
== profile.rs
pub struct Segment;
use super::Segment as S;
";
    assert!(members(spec).is_empty());
}

#[test]
fn comments_strings_and_test_code_are_no_edges() {
    // Each line of b.rs after the first would be an edge back to `a`.
    let spec = r##"
== lib.rs
mod a;
mod b;
== a.rs
use crate::b::B;
== b.rs
pub struct B;
// crate::a::A
/* nested /* crate::a::A */ crate::a::A */
/// [`crate::a::A`]
const S: &str = "crate::a::A";
const R: &str = r#"crate::a::A " crate::a::A"#;
const C: char = '"'; fn l<'a>(x: &'a str) {}
#[cfg(test)]
use crate::a::A;
#[cfg(test)]
fn t() { crate::a::f(); }
#[cfg(test)]
mod tests { use crate::a::A; }
#[cfg(test)]
mod more;
mod b_tests;
"##;
    assert!(members(spec).is_empty());
}

#[test]
fn path_attributes_inline_modules_and_globs_are_followed() {
    let spec = "
== lib.rs
mod a;
mod b;
== a.rs
#\x5bpath = \"a_fit.rs\"]
mod fit;
== a_fit.rs
pub fn fit() { crate::b::inner::g() }
== b.rs
pub mod inner {
    pub fn g() {}
}
mod uses;
== b/uses.rs
use super::super::*;
fn f() { a::fit::fit(); }
";
    assert_eq!(members(spec), vec![names(&["k::a", "k::b"])]);
    // A lone name brought in by a glob: `h` is b's, so `a::x` → `b`.
    let spec = "
== lib.rs
mod a;
mod b;
pub use b::h;
== a.rs
mod x;
pub fn g() {}
== a/x.rs
use crate::*;
fn f() { h(); }
== b.rs
pub fn h() { crate::a::g() }
";
    assert_eq!(members(spec), vec![names(&["k::a", "k::b"])]);
}

#[test]
fn the_known_list_must_match_the_circles_exactly() {
    let circle = |m: &[&str]| graph::Circle {
        members: names(m),
        report: format!("circle {}", m.join(", ")),
    };
    let found = [circle(&["k::a", "k::b"])];
    assert_eq!(unexpected(&found, &[&["k::b", "k::a"]]), "");
    // A new circle, a fixed one still listed, a circle that grew.
    assert!(unexpected(&found, &[]).starts_with("NEW circle k::a, k::b"));
    assert!(unexpected(&[], &[&["k::a", "k::b"]]).contains("no longer a circle"));
    let grown = [circle(&["k::a", "k::b", "k::c"])];
    let p = unexpected(&grown, &[&["k::a", "k::b"]]);
    assert!(p.contains("NEW") && p.contains("no longer a circle"), "{p}");
}

#[test]
fn the_lexer_keeps_identifiers_and_lines_and_drops_literals_and_comments() {
    let src = concat!(
        "a /* b /* c */ d */ e // f\n",
        "r#\"g \" h\"# br\"i\" b'j' '\\'' 'k' '\\u{6c}' \"m\\\"n\"\n",
        "fn o<'p>(q: &'p str) -> r#type { s::t }\n",
        "1.5e3 0..u 1u8\n",
    );
    let idents: Vec<(String, u32)> = lex::tokenize(src)
        .into_iter()
        .filter_map(|t| t.ident().map(|s| (s.to_string(), t.line)))
        .collect();
    let expected = [
        ("a", 1),
        ("e", 1),
        ("fn", 3),
        ("o", 3),
        ("q", 3),
        ("str", 3),
        ("r#type", 3),
        ("s", 3),
        ("t", 3),
        ("u", 4),
    ];
    let expected: Vec<(String, u32)> = expected.iter().map(|(s, l)| (s.to_string(), *l)).collect();
    assert_eq!(idents, expected);
    let strings: Vec<lex::Kind> = lex::tokenize(src)
        .into_iter()
        .map(|t| t.kind)
        .filter(|k| matches!(k, lex::Kind::Str(_)))
        .collect();
    let str_of = |s: &str| lex::Kind::Str(s.to_string());
    assert_eq!(
        strings,
        vec![str_of("g \" h"), str_of("i"), str_of("m\\\"n")]
    );
}
