//! Name resolution over a [`Tree`], the sibling edges it yields, and the
//! circles (strongly connected components of more than one module) among them.

use std::collections::BTreeMap;

use super::tree::Tree;

/// What a path names.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Res {
    /// A module itself.
    Module(usize),
    /// An item (or an unknown name) owned by this module.
    Item(usize),
    /// Something outside the crate (std, another crate, a local variable).
    External,
}

/// Re-export chains longer than this are taken as a loop (`use a::X` in b,
/// `use b::X` in a) and name nothing.
const MAX_DEPTH: u32 = 32;

impl Tree<'_> {
    /// Looks `name` up in module `m`: a child module, an item it defines, a
    /// name it imports (followed to its owner), or a name one of its globs
    /// brings in.
    pub fn lookup(&self, m: usize, name: &str, depth: u32) -> Option<Res> {
        if depth > MAX_DEPTH {
            return None;
        }
        let module = &self.modules[m];
        if let Some(&c) = module.children.get(name) {
            return Some(Res::Module(c));
        }
        if module.items.contains(name) {
            return Some(Res::Item(m));
        }
        if let Some(segs) = module.imports.get(name) {
            return Some(self.resolve(m, segs, depth + 1));
        }
        self.lookup_in_globs(m, name, depth)
    }

    fn lookup_in_globs(&self, m: usize, name: &str, depth: u32) -> Option<Res> {
        for glob in &self.modules[m].globs {
            if let Res::Module(g) = self.resolve(m, glob, depth + 1) {
                if g != m {
                    if let Some(r) = self.lookup(g, name, depth + 1) {
                        return Some(r);
                    }
                }
            }
        }
        None
    }

    /// Resolves `segs` as written in module `m`. A name not found inside a
    /// module of the crate is taken as an item of that module (a macro's
    /// item, say): the edge still goes to the right place.
    pub fn resolve(&self, m: usize, segs: &[String], depth: u32) -> Res {
        if depth > MAX_DEPTH || segs.is_empty() {
            return Res::External;
        }
        let mut cur = m;
        let mut rest = &segs[1..];
        match segs[0].as_str() {
            "crate" | "$crate" => cur = self.modules[m].root,
            "self" => {}
            "super" => {
                let mut k = 0;
                while segs.get(k).is_some_and(|s| s == "super") {
                    match self.modules[cur].parent {
                        Some(p) => cur = p,
                        None => return Res::External,
                    }
                    k += 1;
                }
                rest = &segs[k..];
            }
            "::" => return Res::External,
            first => match self.lookup(m, first, depth + 1) {
                Some(Res::Module(c)) => cur = c,
                Some(other) => return other,
                None => return Res::External,
            },
        }
        for seg in rest {
            match self.lookup(cur, seg, depth + 1) {
                Some(Res::Module(c)) => cur = c,
                Some(other) => return other,
                None => return Res::Item(cur),
            }
        }
        Res::Module(cur)
    }

    /// The module a reference of `m` points into, if inside the crate.
    fn target(&self, m: usize, r: &super::tree::Ref) -> Option<usize> {
        let res = if r.bare {
            // A lone name names something outside the module only through a
            // glob (`use super::*`), and only if it is not a module (a
            // module is no value: that name is a local variable).
            let module = &self.modules[m];
            let name = &r.segs[0];
            if module.globs.is_empty()
                || module.children.contains_key(name)
                || module.items.contains(name)
                || module.imports.contains_key(name)
            {
                return None;
            }
            match self.lookup_in_globs(m, name, 0) {
                Some(Res::Item(o)) => Res::Item(o),
                _ => return None,
            }
        } else {
            self.resolve(m, &r.segs, 0)
        };
        match res {
            Res::Module(t) | Res::Item(t) => Some(t),
            Res::External => None,
        }
    }

    /// root, …, m.
    fn chain(&self, m: usize) -> Vec<usize> {
        let mut chain = vec![m];
        while let Some(p) = self.modules[*chain.last().unwrap_or(&m)].parent {
            chain.push(p);
        }
        chain.reverse();
        chain
    }

    /// Every sibling edge: (parent, from child, to child) → the file:line of
    /// each reference behind it.
    pub fn sibling_edges(&self) -> BTreeMap<(usize, usize, usize), Vec<String>> {
        let mut edges: BTreeMap<(usize, usize, usize), Vec<String>> = BTreeMap::new();
        for (m, module) in self.modules.iter().enumerate() {
            let from_chain = self.chain(m);
            for r in &module.refs {
                let Some(t) = self.target(m, r) else { continue };
                let to_chain = self.chain(t);
                let common = from_chain
                    .iter()
                    .zip(&to_chain)
                    .take_while(|(a, b)| a == b)
                    .count();
                // Same module, an ancestor's own items, a descendant, or
                // another crate: no sibling edge.
                if common == 0 || common == from_chain.len() || common == to_chain.len() {
                    continue;
                }
                let key = (from_chain[common - 1], from_chain[common], to_chain[common]);
                let site = format!("{}:{}", module.file, r.line);
                let sites = edges.entry(key).or_default();
                if !sites.contains(&site) {
                    sites.push(site);
                }
            }
        }
        edges
    }
}

/// A dependency circle among the children of one module.
#[derive(Debug)]
pub struct Circle {
    /// The members' module paths, sorted.
    pub members: Vec<String>,
    /// A readable account: one cycle, one line per edge with the file:line
    /// of the first reference behind it (and how many more), then the other
    /// edges inside the circle the same way.
    pub report: String,
}

/// The circles among siblings: Tarjan's strongly connected components of
/// each parent's children, those of two or more modules.
pub fn circles(tree: &Tree) -> Vec<Circle> {
    let edges = tree.sibling_edges();
    let mut by_parent: BTreeMap<usize, Vec<(usize, usize)>> = BTreeMap::new();
    for &(p, a, b) in edges.keys() {
        by_parent.entry(p).or_default().push((a, b));
    }
    let mut out = Vec::new();
    for (parent, pairs) in by_parent {
        for scc in tarjan(&pairs) {
            if scc.len() < 2 {
                continue;
            }
            let name = |m: usize| tree.modules[m].path.clone();
            let short = |m: usize| {
                let path = &tree.modules[m].path;
                path.rsplit("::").next().unwrap_or(path).to_string()
            };
            let mut members: Vec<String> = scc.iter().map(|&m| name(m)).collect();
            members.sort();
            let inside = |a: usize, b: usize| scc.contains(&a) && scc.contains(&b);
            let cycle = one_cycle(&pairs, &scc);
            let on_cycle: Vec<(usize, usize)> = cycle.windows(2).map(|w| (w[0], w[1])).collect();
            let line = |a: usize, b: usize, sites: &[String]| {
                let more = match sites.len() {
                    0 | 1 => String::new(),
                    n => {
                        let tail = if n > 4 { ", …" } else { "" };
                        format!(
                            "  (+{} more: {}{tail})",
                            n - 1,
                            sites[1..n.min(4)].join(", ")
                        )
                    }
                };
                let first = sites.first().map_or("", String::as_str);
                format!("    {} → {}  {first}{more}\n", short(a), short(b))
            };
            let mut report = format!(
                "circle among the children of `{}`: {}\n  one cycle:\n",
                tree.modules[parent].path,
                members.join(", "),
            );
            for &(a, b) in &on_cycle {
                report += &line(a, b, &edges[&(parent, a, b)]);
            }
            let mut others = String::new();
            for (&(p, a, b), sites) in &edges {
                if p == parent && inside(a, b) && !on_cycle.contains(&(a, b)) {
                    others += &line(a, b, sites);
                }
            }
            if !others.is_empty() {
                report += "  the other edges inside the circle (each lies on a cycle too):\n";
                report += &others;
            }
            out.push(Circle { members, report });
        }
    }
    out
}

/// Strongly connected components of the graph `pairs` (Tarjan, recursive:
/// a parent has a few dozen children at most).
fn tarjan(pairs: &[(usize, usize)]) -> Vec<Vec<usize>> {
    struct State<'a> {
        pairs: &'a [(usize, usize)],
        index: BTreeMap<usize, usize>,
        low: BTreeMap<usize, usize>,
        stack: Vec<usize>,
        out: Vec<Vec<usize>>,
    }
    fn visit(s: &mut State, v: usize) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        let succ: Vec<usize> = s.pairs.iter().filter(|p| p.0 == v).map(|p| p.1).collect();
        for w in succ {
            if !s.index.contains_key(&w) {
                visit(s, w);
                let lw = s.low[&w];
                let lv = s.low.get_mut(&v).expect("visited");
                *lv = (*lv).min(lw);
            } else if s.stack.contains(&w) {
                let iw = s.index[&w];
                let lv = s.low.get_mut(&v).expect("visited");
                *lv = (*lv).min(iw);
            }
        }
        if s.low[&v] == s.index[&v] {
            let mut scc = Vec::new();
            while let Some(w) = s.stack.pop() {
                scc.push(w);
                if w == v {
                    break;
                }
            }
            s.out.push(scc);
        }
    }
    let mut s = State {
        pairs,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        out: Vec::new(),
    };
    let mut nodes: Vec<usize> = pairs.iter().flat_map(|&(a, b)| [a, b]).collect();
    nodes.sort_unstable();
    nodes.dedup();
    for v in nodes {
        if !s.index.contains_key(&v) {
            visit(&mut s, v);
        }
    }
    s.out
}

/// A shortest cycle through the smallest member of `scc` (breadth first),
/// as start, …, start.
fn one_cycle(pairs: &[(usize, usize)], scc: &[usize]) -> Vec<usize> {
    let start = scc.iter().copied().min().unwrap_or_default();
    let mut came_from: BTreeMap<usize, usize> = BTreeMap::new();
    let mut queue = std::collections::VecDeque::from([start]);
    while let Some(v) = queue.pop_front() {
        for &(a, b) in pairs {
            if a != v || !scc.contains(&b) {
                continue;
            }
            if b == start {
                let mut path = vec![start, v];
                let mut cur = v;
                while let Some(&p) = came_from.get(&cur) {
                    path.push(p);
                    cur = p;
                }
                path.reverse();
                return path;
            }
            if b != start && !came_from.contains_key(&b) {
                came_from.insert(b, v);
                queue.push_back(b);
            }
        }
    }
    vec![start]
}
