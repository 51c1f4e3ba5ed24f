//! Inside every crate, modules import one way, and files stay small (ARCHITECTURE.md,
//! "Modules"). For each crate's module tree this test reads the Rust sources (comments,
//! strings and `#[cfg(test)]` modules left out), finds every path a module names
//! (`use crate::…`, `super::…`, `self::…`, a child module's `child::…`), follows
//! re-exports to the module that defines the item, and fails on:
//!
//! - a **circle**: a module that imports, directly or through others, a module that imports
//!   it back. A parent's `pub use child::Item` (re-exporting a child's item, as a crate root
//!   does) is the module's surface, not an import, and is not counted;
//! - a **file over 700 lines** before its `#[cfg(test)]` module, in any `src/` folder.
//!
//! It reads text, not the compiler's resolution: macros and `#[path]` are not followed (the
//! project uses neither for modules).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The most lines a source file may have before its `#[cfg(test)]` module.
const MAX_LINES: usize = 700;

fn root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    here.canonicalize().unwrap_or(here)
}

/// `file` relative to the repository, for messages.
fn rel(file: &Path) -> String {
    file.strip_prefix(root())
        .unwrap_or(file)
        .display()
        .to_string()
}

/// A module path from the crate root (`[]` is the root, `["lanes", "exact"]`, …).
type ModPath = Vec<String>;

/// `text` with comments, string and char literals blanked (newlines kept, so line numbers
/// hold) and every `#[cfg(test)]` item removed.
fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let rest = &b[i..];
        if rest.starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if rest.starts_with(b"/*") {
            let mut depth = 0;
            while i < b.len() {
                if b[i..].starts_with(b"/*") {
                    depth += 1;
                    i += 2;
                } else if b[i..].starts_with(b"*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if b[i] == b'\n' {
                        out.push(b'\n');
                    }
                    i += 1;
                }
            }
        } else if let Some(len) = raw_string_len(rest) {
            out.extend(rest[..len].iter().filter(|&&c| c == b'\n'));
            out.push(b'"');
            i += len;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                if i < b.len() && b[i] == b'\n' {
                    out.push(b'\n');
                }
                i += 1;
            }
            i += 1;
            out.extend_from_slice(b"\"\"");
        } else if b[i] == b'\'' && char_literal_len(rest).is_some() {
            i += char_literal_len(rest).unwrap_or(1);
            out.extend_from_slice(b"' '");
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    strip_cfg_test(&String::from_utf8_lossy(&out))
}

/// The length of a raw string literal (`r"…"`, `r#"…"#`, `br"…"`) at the start of `s`.
fn raw_string_len(s: &[u8]) -> Option<usize> {
    let start = if s.starts_with(b"br") {
        2
    } else if s.starts_with(b"r") {
        1
    } else {
        return None;
    };
    let hashes = s[start..].iter().take_while(|&&c| c == b'#').count();
    if s.get(start + hashes) != Some(&b'"') {
        return None;
    }
    let mut close = vec![b'"'];
    close.extend(std::iter::repeat_n(b'#', hashes));
    let body = start + hashes + 1;
    s[body..]
        .windows(close.len())
        .position(|w| w == close.as_slice())
        .map(|p| body + p + close.len())
}

/// The length of a char literal (`'a'`, `'\n'`, `'\u{1F600}'`) at the start of `s`, not a
/// lifetime (`'a`).
fn char_literal_len(s: &[u8]) -> Option<usize> {
    if s.get(1) == Some(&b'\\') {
        let end = s[2..].iter().position(|&c| c == b'\'')?;
        return Some(end + 3);
    }
    let ch = std::str::from_utf8(&s[1..s.len().min(6)])
        .ok()
        .or_else(|| {
            (2..6)
                .rev()
                .find_map(|n| std::str::from_utf8(&s[1..s.len().min(n)]).ok())
        })?
        .chars()
        .next()?;
    let n = ch.len_utf8();
    (s.get(1 + n) == Some(&b'\'')).then_some(n + 2)
}

/// `code` without the items that follow a `#[cfg(test)]` attribute (to their closing `}` or
/// `;`), lines kept.
fn strip_cfg_test(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let item = &rest[at..];
        let end = item_end(item);
        out.extend(item[..end].chars().filter(|&c| c == '\n'));
        rest = &item[end..];
    }
    out.push_str(rest);
    out
}

/// Where the item starting at `s` ends: after its balanced `{ … }` or its `;`.
fn item_end(s: &str) -> usize {
    let mut depth = 0usize;
    for (i, c) in s.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth = depth.saturating_sub(1);
                if depth == 0 {
                    return i + 1;
                }
            }
            ';' if depth == 0 => return i + 1,
            _ => {}
        }
    }
    s.len()
}

/// One module: its file, its child modules, and the paths its code names.
#[derive(Debug, Default)]
struct Module {
    file: PathBuf,
    children: BTreeSet<String>,
    /// `use` items: the name they bind → the absolute path, and whether it is a re-export
    /// (`pub`/`pub(crate)`/`pub(super)` use) rather than an import.
    uses: BTreeMap<String, (ModPath, bool)>,
    /// Absolute paths named outside re-exports (imports and paths in code).
    named: Vec<ModPath>,
}

/// Splits `use` trees into flat paths: `a::{b, c::{d as e}}` → `a::b`, `a::c::d as e`.
fn expand_use(tree: &str) -> Vec<String> {
    let tree = tree.trim();
    let Some(open) = tree.find('{') else {
        return vec![tree.split_whitespace().collect::<Vec<_>>().join(" ")];
    };
    let prefix = tree[..open].trim();
    let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&inner[start..]);
    parts
        .into_iter()
        .filter(|p| !p.trim().is_empty())
        .flat_map(|p| {
            expand_use(p)
                .into_iter()
                .map(|s| format!("{prefix}{s}"))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// `path` (segments as written) made absolute from module `here`.
fn absolute(here: &ModPath, children: &BTreeSet<String>, segs: &[&str]) -> Option<ModPath> {
    let mut out: ModPath;
    let mut rest = segs;
    match segs.first()? {
        &"crate" => {
            out = Vec::new();
            rest = &segs[1..];
        }
        &"self" => {
            out = here.clone();
            rest = &segs[1..];
        }
        &"super" => {
            out = here.clone();
            while rest.first() == Some(&"super") {
                out.pop()?;
                rest = &rest[1..];
            }
        }
        first if children.contains(*first) => out = here.clone(),
        _ => return None,
    }
    out.extend(rest.iter().map(|s| s.to_string()));
    Some(out)
}

fn is_ident(s: &str) -> bool {
    !s.is_empty()
        && s.chars().all(|c| c.is_alphanumeric() || c == '_')
        && !s.starts_with(|c: char| c.is_ascii_digit())
}

/// Reads the module in `file` at `path`, and its children, into `modules`.
fn read_module(file: &Path, path: ModPath, modules: &mut BTreeMap<ModPath, Module>) {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let code = code_only(&text);
    let mut m = Module {
        file: file.to_path_buf(),
        ..Module::default()
    };
    // Child modules: `mod name;` (a file) and `mod name { … }` (inline, read as part of
    // this file: its paths count as this module's).
    let words: Vec<&str> = code
        .split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ';' || c == '{'))
        .filter(|w| !w.is_empty())
        .collect();
    for w in words.windows(2) {
        if w[0] == "mod" {
            let name = w[1].trim_end_matches([';', '{']);
            if is_ident(name) && w[1].ends_with(';') {
                m.children.insert(name.to_string());
            }
        }
    }
    // `use` items.
    let mut search = 0;
    while let Some(at) = code[search..].find("use ") {
        let at = search + at;
        search = at + 4;
        let before = code[..at].trim_end();
        let word_start = at == 0
            || !code[..at]
                .chars()
                .last()
                .is_some_and(|c| c.is_alphanumeric() || c == '_');
        if !word_start {
            continue;
        }
        let visible = ["pub", "pub(crate)", "pub(super)"]
            .iter()
            .any(|v| before.ends_with(v));
        let Some(end) = code[at..].find(';') else {
            continue;
        };
        for flat in expand_use(&code[at + 4..at + end]) {
            let (p, alias) = match flat.split_once(" as ") {
                Some((p, a)) => (p.trim().to_string(), Some(a.trim().to_string())),
                None => (flat.trim().to_string(), None),
            };
            let segs: Vec<&str> = p.split("::").map(str::trim).collect();
            let segs: Vec<&str> = match segs.last() {
                Some(&"self") => segs[..segs.len() - 1].to_vec(),
                _ => segs,
            };
            let Some(abs) = absolute(&path, &m.children, &segs) else {
                continue;
            };
            // Re-exporting a descendant's item is this module's surface, not an import.
            let reexport = visible && abs.len() > path.len() + 1 && abs.starts_with(&path) && {
                let child = &abs[path.len()];
                m.children.contains(child)
            };
            let name = alias.unwrap_or_else(|| abs.last().cloned().unwrap_or_default());
            if name != "*" && name != "_" {
                m.uses.insert(name, (abs.clone(), reexport));
            }
            if !reexport {
                m.named.push(abs);
            }
        }
        search = at + end;
    }
    // Paths in code: `crate::a::b`, `super::x`, `self::y`, `child::z`.
    let bytes = code.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i] as char;
        let prev = if i == 0 { ' ' } else { bytes[i - 1] as char };
        if (c.is_alphabetic() || c == '_')
            && !(prev.is_alphanumeric() || prev == '_' || prev == ':')
        {
            let mut j = i;
            while j < bytes.len()
                && ((bytes[j] as char).is_alphanumeric()
                    || bytes[j] == b'_'
                    || bytes[j..].starts_with(b"::"))
            {
                j += if bytes[j..].starts_with(b"::") { 2 } else { 1 };
            }
            let text = code[i..j].trim_end_matches(':');
            let segs: Vec<&str> = text.split("::").collect();
            if segs.len() > 1
                && !is_in_use_item(&code, i)
                && let Some(abs) = absolute(&path, &m.children, &segs)
            {
                m.named.push(abs);
            }
            i = j.max(i + 1);
        } else {
            i += 1;
        }
    }
    let children = m.children.clone();
    let dir = module_dir(file, path.is_empty());
    modules.insert(path.clone(), m);
    for child in children {
        let flat = dir.join(format!("{child}.rs"));
        let nested = dir.join(&child).join("mod.rs");
        let child_file = if flat.exists() { flat } else { nested };
        let mut child_path = path.clone();
        child_path.push(child);
        read_module(&child_file, child_path, modules);
    }
}

/// Whether position `at` of `code` lies inside a `use … ;` item (those are read separately).
fn is_in_use_item(code: &str, at: usize) -> bool {
    let start = code[..at].rfind(';').map_or(0, |p| p + 1);
    let start = start.max(code[..at].rfind('}').map_or(0, |p| p + 1));
    let head = code[start..at].trim_start();
    let head = head
        .trim_start_matches("pub(crate) ")
        .trim_start_matches("pub(super) ");
    let head = head.trim_start_matches("pub ");
    head.starts_with("use ") || head.split_whitespace().any(|w| w == "use")
}

/// The folder holding the child modules of the module in `file`.
fn module_dir(file: &Path, is_root: bool) -> PathBuf {
    let parent = file.parent().expect("a file in a folder").to_path_buf();
    let name = file.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    if is_root || name == "mod" {
        parent
    } else {
        parent.join(name)
    }
}

/// The module that defines what `path` names: its longest module prefix, following `use`
/// items of each module on the way to the item they bind.
fn resolve(modules: &BTreeMap<ModPath, Module>, path: &[String], depth: usize) -> ModPath {
    let mut here: ModPath = Vec::new();
    for (k, seg) in path.iter().enumerate() {
        let Some(m) = modules.get(&here) else {
            return here;
        };
        if m.children.contains(seg) {
            here.push(seg.clone());
            continue;
        }
        if let Some((target, _)) = m.uses.get(seg)
            && depth < 16
            && target.as_slice() != path
        {
            let mut full = target.clone();
            full.extend(path[k + 1..].iter().cloned());
            return resolve(modules, &full, depth + 1);
        }
        return here;
    }
    here
}

/// Module → the modules it imports (resolved; itself left out).
fn import_graph(modules: &BTreeMap<ModPath, Module>) -> BTreeMap<ModPath, BTreeSet<ModPath>> {
    let mut graph = BTreeMap::new();
    for (path, m) in modules {
        let targets: BTreeSet<ModPath> = m
            .named
            .iter()
            .map(|p| resolve(modules, p, 0))
            .filter(|t| t != path && modules.contains_key(t))
            .collect();
        graph.insert(path.clone(), targets);
    }
    graph
}

/// The strongly connected groups of more than one module (Tarjan).
fn circles(graph: &BTreeMap<ModPath, BTreeSet<ModPath>>) -> Vec<Vec<ModPath>> {
    struct State<'a> {
        graph: &'a BTreeMap<ModPath, BTreeSet<ModPath>>,
        index: BTreeMap<&'a ModPath, usize>,
        low: BTreeMap<&'a ModPath, usize>,
        stack: Vec<&'a ModPath>,
        on_stack: BTreeSet<&'a ModPath>,
        out: Vec<Vec<ModPath>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a ModPath) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on_stack.insert(v);
        for w in s.graph.get(v).into_iter().flatten() {
            let Some((w, _)) = s.graph.get_key_value(w) else {
                continue;
            };
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).expect("visited");
                *lv = (*lv).min(lw);
            } else if s.on_stack.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).expect("visited");
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut group = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on_stack.remove(w);
                group.push(w.clone());
                if w == v {
                    break;
                }
            }
            if group.len() > 1 {
                group.sort();
                s.out.push(group);
            }
        }
    }
    let mut s = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in graph.keys() {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

/// Every crate's root source file, relative to the repository: the main workspace's
/// members, the Python package and the fuzz targets' library.
fn crate_roots() -> Vec<PathBuf> {
    let mut roots = Vec::new();
    let mut folders: Vec<PathBuf> = std::fs::read_dir(root().join("crates"))
        .expect("crates/")
        .map(|e| e.expect("entry").path())
        .collect();
    folders.extend(["xtask", "benches", "fuzz"].map(|f| root().join(f)));
    folders.sort();
    for folder in folders {
        for candidate in ["src/lib.rs", "src/main.rs", "lib.rs"] {
            let file = folder.join(candidate);
            if file.exists() {
                roots.push(file);
            }
        }
    }
    roots
}

fn show(p: &ModPath) -> String {
    if p.is_empty() {
        "crate".into()
    } else {
        p.join("::")
    }
}

#[test]
fn modules_import_one_way_in_every_crate() {
    let roots = crate_roots();
    assert!(roots.len() >= 15, "found only {} crate roots", roots.len());
    let mut problems = Vec::new();
    for root_file in &roots {
        let mut modules = BTreeMap::new();
        read_module(root_file, Vec::new(), &mut modules);
        let graph = import_graph(&modules);
        for group in circles(&graph) {
            let edges: Vec<String> = group
                .iter()
                .flat_map(|a| {
                    graph[a]
                        .iter()
                        .filter(|b| group.contains(b))
                        .map(move |b| format!("{} → {}", show(a), show(b)))
                })
                .collect();
            problems.push(format!(
                "{}: a circle of modules: {}",
                rel(root_file),
                edges.join(", ")
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn no_source_file_is_over_the_line_limit() {
    let mut problems = Vec::new();
    let mut files = Vec::new();
    for root_file in crate_roots() {
        let mut modules = BTreeMap::new();
        read_module(&root_file, Vec::new(), &mut modules);
        files.extend(modules.into_values().map(|m| m.file));
    }
    for file in files {
        let text = std::fs::read_to_string(&file).expect("source file");
        let lines = text
            .lines()
            .take_while(|l| l.trim() != "#[cfg(test)]")
            .count();
        if lines > MAX_LINES {
            problems.push(format!(
                "{}: {lines} lines before its tests (at most {MAX_LINES})",
                rel(&file)
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The checks can fail: made-up module trees with a circle (direct, through a third module,
/// through a re-export) are caught, and one-way trees pass.
#[test]
fn the_checks_catch_circles() {
    let dir = tempfile::tempdir().expect("temporary folder");
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::create_dir_all(p.parent().expect("parent")).expect("folders");
        std::fs::write(p, text).expect("write");
    };
    let check = |lib: &str| {
        let mut modules = BTreeMap::new();
        read_module(&dir.path().join(lib), Vec::new(), &mut modules);
        circles(&import_graph(&modules))
            .into_iter()
            .map(|g| g.iter().map(show).collect::<Vec<_>>().join(" "))
            .collect::<Vec<_>>()
    };
    // a → b → c → a, through the crate root's re-export of C.
    write(
        "one/lib.rs",
        "mod a;\nmod b;\nmod c;\npub use c::C;\n/// docs name crate::b::B\npub fn f() {}\n",
    );
    write("one/a.rs", "use crate::b::B;\npub struct A;\n");
    write("one/b.rs", "pub struct B(pub crate::C);\n");
    write(
        "one/c.rs",
        "pub struct C;\nfn g() { let s = \"crate::b\"; super::a::A; }\n#[cfg(test)]\nmod tests { use crate::b::B; }\n",
    );
    assert_eq!(check("one/lib.rs"), ["a b c"]);
    // A parent whose code uses its child, and the child a parent's item: a circle.
    write("two/lib.rs", "mod lanes;\n");
    write(
        "two/lanes/mod.rs",
        "mod exact;\npub struct F8;\npub fn run() { exact::go() }\n",
    );
    write("two/lanes/exact.rs", "use super::F8;\npub fn go() {}\n");
    assert_eq!(check("two/lib.rs"), ["lanes lanes::exact"]);
    // One-way: the parent only re-exports its children, which use a sibling leaf.
    write("three/lib.rs", "mod lanes;\npub use lanes::{go, F8};\n");
    write(
        "three/lanes/mod.rs",
        "mod exact;\nmod f8;\npub use exact::go;\npub use f8::F8;\n",
    );
    write(
        "three/lanes/exact.rs",
        "use super::F8;\npub fn go() -> F8 { super::f8::F8 }\n",
    );
    write("three/lanes/f8.rs", "pub struct F8;\n");
    assert_eq!(check("three/lib.rs"), Vec::<String>::new());
    assert_eq!(
        expand_use("crate::{a::B, c::{D as E, self}}"),
        ["crate::a::B", "crate::c::D as E", "crate::c::self"]
    );
}
