//! The module tree of a crate, read from its root file the way rustc finds
//! modules (`mod x;` → `x.rs` or `x/mod.rs`, `path` attributes, inline
//! `mod x { … }`), and what each module's own code names: its `use` leaves,
//! the paths in its code, its glob imports and the items it defines.
//! Test code is left out: `#[cfg(test)]` items (modules, uses, functions)
//! and modules whose file ends in `_tests.rs`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use super::lex::{tokenize, Kind, Token};

/// One module: a file module, an inline module or a crate root.
#[derive(Debug, Default)]
pub struct Module {
    /// `crate_name::a::b`.
    pub path: String,
    pub parent: Option<usize>,
    /// The crate root's id (itself for a root).
    pub root: usize,
    /// The file its code is in, relative to the workspace (for messages).
    pub file: String,
    pub children: BTreeMap<String, usize>,
    /// Names brought in by `use` (a `pub use` re-export is one too): name → path.
    pub imports: BTreeMap<String, Vec<String>>,
    /// `use path::*` prefixes.
    pub globs: Vec<Vec<String>>,
    /// Names of the items it defines (fn, struct, enum, trait, type, const,
    /// static, union, macro_rules).
    pub items: BTreeSet<String>,
    /// The paths its own code names (its `use` leaves included), with lines.
    pub refs: Vec<Ref>,
}

/// A path named at one line of a module's code.
#[derive(Debug, Clone, PartialEq)]
pub struct Ref {
    pub segs: Vec<String>,
    pub line: u32,
    /// A lone identifier: it can only name a glob-imported item.
    pub bare: bool,
}

/// All modules of the crates read so far, and which files they came from.
pub struct Tree<'a> {
    read: &'a dyn Fn(&Path) -> Option<String>,
    pub modules: Vec<Module>,
    /// Files read as modules.
    pub files: BTreeSet<PathBuf>,
    /// Files of test modules, and the folders of their children.
    pub test_files: BTreeSet<PathBuf>,
    /// `mod x;` whose file is missing (the check fails on any).
    pub missing: Vec<String>,
}

/// Where a module's code is and where its children's files are.
struct Place {
    file: PathBuf,
    /// Folder of `mod x;` children without a `path` attribute.
    child_dir: PathBuf,
    /// Folder a `path` attribute is relative to.
    attr_dir: PathBuf,
}

const ITEM_KEYWORDS: &[&str] = &[
    "fn", "struct", "enum", "trait", "type", "const", "static", "union",
];

impl<'a> Tree<'a> {
    /// `read` returns a file's text (the real file system in the check, a
    /// map in the unit tests).
    pub fn new(read: &'a dyn Fn(&Path) -> Option<String>) -> Self {
        Tree {
            read,
            modules: Vec::new(),
            files: BTreeSet::new(),
            test_files: BTreeSet::new(),
            missing: Vec::new(),
        }
    }

    /// Reads the crate whose root file is `root_file`; returns the root's id.
    pub fn add_crate(&mut self, name: &str, root_file: &Path) -> usize {
        let id = self.modules.len();
        self.modules.push(Module {
            path: name.to_string(),
            root: id,
            ..Module::default()
        });
        let dir = root_file.parent().unwrap_or(Path::new("")).to_path_buf();
        let place = Place {
            file: root_file.to_path_buf(),
            child_dir: dir.clone(),
            attr_dir: dir,
        };
        self.load_file(id, place);
        id
    }

    fn load_file(&mut self, id: usize, place: Place) {
        self.modules[id].file = place.file.display().to_string();
        let Some(src) = (self.read)(&place.file) else {
            self.missing
                .push(format!("{}: cannot read", place.file.display()));
            return;
        };
        self.files.insert(place.file.clone());
        let toks = tokenize(&src);
        self.parse_body(&toks, 0, toks.len(), id, &place);
    }

    fn new_child(&mut self, parent: usize, name: &str, file: String) -> usize {
        let id = self.modules.len();
        let p = &self.modules[parent];
        let module = Module {
            path: format!("{}::{}", p.path, name),
            parent: Some(parent),
            root: p.root,
            file,
            ..Module::default()
        };
        self.modules.push(module);
        self.modules[parent].children.insert(name.to_string(), id);
        id
    }

    /// Reads the items in `toks[i..end]`, the code of module `id`.
    fn parse_body(&mut self, toks: &[Token], mut i: usize, end: usize, id: usize, place: &Place) {
        let mut test_item = false;
        let mut path_attr: Option<String> = None;
        while i < end {
            let t = &toks[i];
            if t.is_punct('#') {
                let open = if toks.get(i + 1).is_some_and(|t| t.is_punct('!')) {
                    i + 2
                } else {
                    i + 1
                };
                if toks.get(open).is_some_and(|t| t.is_punct('[')) {
                    let close = matching(toks, open, end);
                    let attr = &toks[open + 1..close.min(end)];
                    // An inner `#![…]` describes the enclosing module, not the next item.
                    test_item |= open == i + 1 && is_test_cfg(attr);
                    if let [a, b, c] = attr {
                        if let (true, true, Kind::Str(p)) =
                            (a.is_ident("path"), b.is_punct('='), &c.kind)
                        {
                            path_attr = Some(p.clone());
                        }
                    }
                    i = close + 1;
                    continue;
                }
            }
            if t.is_ident("pub") && toks.get(i + 1).is_some_and(|t| t.is_punct('(')) {
                i = matching(toks, i + 1, end) + 1;
                continue;
            }
            if t.is_ident("pub") {
                i += 1;
                continue;
            }
            let next = toks.get(i + 1).and_then(Token::ident).map(str::to_string);
            if t.is_ident("mod") && next.is_some() {
                let name = next.unwrap_or_default();
                let after = i + 2;
                let inline = toks.get(after).is_some_and(|t| t.is_punct('{'));
                let block_end = if inline {
                    matching(toks, after, end)
                } else {
                    after
                };
                let attr = path_attr.take();
                let had_path_attr = attr.is_some();
                let file = self.child_file(place, &name, attr, inline);
                let is_mod_rs = file.file_name().is_some_and(|f| f == "mod.rs");
                let own_dir = file.parent().unwrap_or(Path::new("")).to_path_buf();
                let is_test = test_item || file.to_string_lossy().ends_with("_tests.rs");
                if is_test {
                    if !inline {
                        let dir = if is_mod_rs {
                            own_dir
                        } else {
                            file.with_extension("")
                        };
                        self.test_files.insert(dir);
                        self.test_files.insert(file);
                    }
                } else if inline {
                    let child = self.new_child(id, &name, place.file.display().to_string());
                    let dir = place.child_dir.join(&name);
                    let inner = Place {
                        file: place.file.clone(),
                        child_dir: dir.clone(),
                        attr_dir: dir,
                    };
                    self.parse_body(toks, after + 1, block_end, child, &inner);
                } else {
                    let child = self.new_child(id, &name, String::new());
                    if (self.read)(&file).is_none() {
                        self.missing.push(format!(
                            "{}:{}: `mod {name};` has no file {}",
                            place.file.display(),
                            t.line,
                            file.display()
                        ));
                    }
                    // A file named by a `path` attribute keeps its children
                    // beside it, as a mod.rs does.
                    let child_dir = if is_mod_rs || had_path_attr {
                        own_dir.clone()
                    } else {
                        own_dir.join(&name)
                    };
                    let inner = Place {
                        file,
                        child_dir,
                        attr_dir: own_dir,
                    };
                    self.load_file(child, inner);
                }
                test_item = false;
                i = block_end + 1;
                continue;
            }
            path_attr = None;
            if test_item {
                test_item = false;
                i = item_end(toks, i, end) + 1;
                continue;
            }
            if t.is_ident("use") {
                let mut j = i + 1;
                let mut leaves = Vec::new();
                use_tree(toks, &mut j, &[], &mut leaves);
                for (segs, name, line) in leaves {
                    let module = &mut self.modules[id];
                    match name {
                        UseName::Glob => module.globs.push(segs.clone()),
                        UseName::Named(n) => {
                            module.imports.insert(n, segs.clone());
                        }
                        UseName::Underscore => {}
                    }
                    module.refs.push(Ref {
                        segs,
                        line,
                        bare: false,
                    });
                }
                while j < end && !toks[j].is_punct(';') {
                    j += 1;
                }
                i = j + 1;
                continue;
            }
            if let Some(kw) = t.ident() {
                if ITEM_KEYWORDS.contains(&kw) || kw == "macro_rules" {
                    let name_at = if kw == "macro_rules" { i + 2 } else { i + 1 };
                    if let Some(name) = toks.get(name_at).and_then(Token::ident) {
                        if name != "_" && name != "fn" {
                            self.modules[id].items.insert(name.to_string());
                        }
                    }
                }
            }
            i = self.read_path(toks, i, end, id);
        }
    }

    /// The file of `mod name;` declared at `place`.
    fn child_file(
        &self,
        place: &Place,
        name: &str,
        path_attr: Option<String>,
        inline: bool,
    ) -> PathBuf {
        if let Some(p) = path_attr {
            return place.attr_dir.join(p);
        }
        if inline {
            return place.file.clone();
        }
        let flat = place.child_dir.join(format!("{name}.rs"));
        let nested = place.child_dir.join(name).join("mod.rs");
        if (self.read)(&flat).is_none() && (self.read)(&nested).is_some() {
            nested
        } else {
            flat
        }
    }

    /// Records the path starting at `toks[i]`, if one does; returns the index
    /// after it.
    fn read_path(&mut self, toks: &[Token], i: usize, end: usize, id: usize) -> usize {
        let prev = i.checked_sub(1).map(|p| &toks[p]);
        let after_dot_or_sep = prev.is_some_and(|p| p.is_punct('.') || p.kind == Kind::PathSep);
        let dollar_crate =
            toks[i].is_punct('$') && toks.get(i + 1).is_some_and(|t| t.is_ident("crate"));
        let (mut segs, mut j) = match (&toks[i].kind, dollar_crate) {
            (_, true) => (vec!["$crate".to_string()], i + 2),
            (Kind::Ident(s), false) if !after_dot_or_sep => (vec![s.clone()], i + 1),
            (Kind::PathSep, false) if prev.is_none_or(|p| p.ident().is_none()) => {
                // `::std::x`: a path from the extern prelude; skip it whole.
                let mut j = i;
                while toks.get(j).is_some_and(|t| t.kind == Kind::PathSep)
                    && toks.get(j + 1).is_some_and(|t| t.ident().is_some())
                {
                    j += 2;
                }
                return j.max(i + 1);
            }
            _ => return i + 1,
        };
        while j + 1 < end && toks[j].kind == Kind::PathSep {
            match toks[j + 1].ident() {
                Some(s) => segs.push(s.to_string()),
                None => break,
            }
            j += 2;
        }
        let line = toks[i].line;
        let next = toks.get(j);
        if segs.len() >= 2 {
            self.modules[id].refs.push(Ref {
                segs,
                line,
                bare: false,
            });
        } else if !dollar_crate
            && !next.is_some_and(|n| n.is_punct(':') || n.is_punct('!') || n.kind == Kind::PathSep)
        {
            self.modules[id].refs.push(Ref {
                segs,
                line,
                bare: true,
            });
        }
        j
    }
}

/// `cfg(test)` or `cfg(all(test, …))`.
fn is_test_cfg(attr: &[Token]) -> bool {
    let idents: Vec<&str> = attr
        .iter()
        .filter_map(|t| match &t.kind {
            Kind::Ident(s) => Some(s.as_str()),
            _ => None,
        })
        .collect();
    matches!(idents.as_slice(), ["cfg", "test"]) || idents.starts_with(&["cfg", "all", "test"])
}

/// The index of the bracket closing the one at `open` (or `end - 1`).
fn matching(toks: &[Token], open: usize, end: usize) -> usize {
    scan(toks, open, end, |_| true, false)
}

/// The last token of the item starting at `i`: its `;`, or the brace that
/// closes its body (`use`, `const`, `static`, `type` and `let` end at `;`).
fn item_end(toks: &[Token], i: usize, end: usize) -> usize {
    let to_semicolon = toks[i]
        .ident()
        .is_some_and(|k| matches!(k, "use" | "const" | "static" | "type" | "let"));
    scan(toks, i, end, |c| c == '}' && !to_semicolon, true)
}

/// Walks `toks[from..end]` keeping count of open brackets; stops at a
/// closing bracket `c` that closes the first one if `at_close(c)`, or at a
/// `;` outside brackets if `at_semicolon`. Returns its index (or `end - 1`).
fn scan(
    toks: &[Token],
    from: usize,
    end: usize,
    at_close: impl Fn(char) -> bool,
    at_semicolon: bool,
) -> usize {
    let mut depth = 0i32;
    for (k, t) in toks.iter().enumerate().take(end).skip(from) {
        match t.kind {
            Kind::Punct('(' | '[' | '{') => depth += 1,
            Kind::Punct(c @ (')' | ']' | '}')) => {
                depth -= 1;
                if depth == 0 && at_close(c) {
                    return k;
                }
            }
            Kind::Punct(';') if depth == 0 && at_semicolon => return k,
            _ => {}
        }
    }
    end.saturating_sub(1)
}

/// What a `use` leaf brings into scope.
#[derive(Debug, PartialEq)]
enum UseName {
    Named(String),
    Glob,
    Underscore,
}

/// Reads one use tree at `toks[*i]` under `prefix`, pushing its leaves
/// (full path, name, line).
fn use_tree(
    toks: &[Token],
    i: &mut usize,
    prefix: &[String],
    leaves: &mut Vec<(Vec<String>, UseName, u32)>,
) {
    let mut segs = prefix.to_vec();
    if toks.get(*i).is_some_and(|t| t.kind == Kind::PathSep) {
        segs.push("::".to_string());
        *i += 1;
    }
    while let Some(t) = toks.get(*i) {
        match &t.kind {
            Kind::Ident(s) => {
                let in_group_self = s == "self" && !segs.is_empty() && segs.len() == prefix.len();
                if !in_group_self {
                    segs.push(s.clone());
                }
                *i += 1;
                if !in_group_self && toks.get(*i).is_some_and(|t| t.kind == Kind::PathSep) {
                    *i += 1;
                    continue;
                }
                let mut name = UseName::Named(segs.last().cloned().unwrap_or_default());
                if toks.get(*i).is_some_and(|t| t.is_ident("as")) {
                    name = match toks.get(*i + 1).and_then(Token::ident) {
                        Some("_") | None => UseName::Underscore,
                        Some(alias) => UseName::Named(alias.to_string()),
                    };
                    *i += 2;
                }
                leaves.push((segs, name, t.line));
                return;
            }
            Kind::Punct('*') => {
                leaves.push((segs, UseName::Glob, t.line));
                *i += 1;
                return;
            }
            Kind::Punct('{') => {
                *i += 1;
                while toks.get(*i).is_some_and(|t| !t.is_punct('}')) {
                    let before = *i;
                    use_tree(toks, i, &segs, leaves);
                    if toks.get(*i).is_some_and(|t| t.is_punct(',')) {
                        *i += 1;
                    }
                    if *i == before {
                        *i += 1;
                    }
                }
                *i += 1;
                return;
            }
            _ => return,
        }
    }
}
