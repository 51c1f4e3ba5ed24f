//! ARCHITECTURE.md states which crate may depend on what; this test reads its crates table
//! and its dependency rules (the one place they are written) and checks them against
//! `cargo metadata`, so the document and the code cannot drift apart. The crates outside the
//! main workspace (the Python package and the fuzz targets, each its own workspace) are read
//! with `cargo metadata --no-deps` and checked against their rows too.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// The kinds of crate the table may name.
const KINDS: [&str; 6] = ["pure", "files", "facade", "binding", "test", "tool"];

/// The crates that are their own workspace (they link against Python, or libFuzzer).
const OUTSIDE_WORKSPACES: [&str; 2] = ["crates/python", "fuzz"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The backticked words of a table cell.
fn ticked(cell: &str) -> Vec<String> {
    cell.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// The body rows of the first Markdown table after `heading`, as trimmed cells.
fn table(doc: &str, heading: &str) -> Vec<Vec<String>> {
    let start = doc
        .find(heading)
        .unwrap_or_else(|| panic!("ARCHITECTURE.md has no {heading:?} section"));
    doc[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            l.trim()
                .trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

/// One row of the crates table.
struct CrateRow {
    folder: String,
    kind: String,
    /// The `depends on` cell: workspace crates without `cafm-`, governed externals.
    deps: BTreeSet<String>,
}

/// What ARCHITECTURE.md says.
struct Doc {
    crates: BTreeMap<String, CrateRow>,
    /// External crate → the only packages allowed it as a normal dependency.
    may_use: BTreeMap<String, BTreeSet<String>>,
    /// Packages and externals no pure crate may reach, even indirectly.
    forbidden_for_pure: BTreeSet<String>,
    /// The packages under the pure rule.
    pure: BTreeSet<String>,
    /// Packages that must be a pure facade.
    facades: BTreeSet<String>,
}

fn read_doc() -> Doc {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let mut crates = BTreeMap::new();
    for row in table(&text, "## Crates") {
        assert_eq!(row.len(), 5, "crates table row {row:?}: want 5 cells");
        let deps = row[4]
            .split(',')
            .map(str::trim)
            .filter(|d| !d.is_empty() && *d != "—")
            .map(str::to_string)
            .collect();
        let row_ = CrateRow {
            folder: ticked(&row[0]).concat(),
            kind: row[2].clone(),
            deps,
        };
        crates.insert(ticked(&row[1]).concat(), row_);
    }
    let mut doc = Doc {
        crates,
        may_use: BTreeMap::new(),
        forbidden_for_pure: BTreeSet::new(),
        pure: BTreeSet::new(),
        facades: BTreeSet::new(),
    };
    for row in table(&text, "## Dependency rules") {
        assert_eq!(row.len(), 2, "rules table row {row:?}: want 2 cells");
        let allowed: BTreeSet<String> = ticked(&row[1]).into_iter().collect();
        if row[0].starts_with("may use") {
            for ext in ticked(&row[0]) {
                doc.may_use.insert(ext, allowed.clone());
            }
        } else if row[0].starts_with("pure:") {
            doc.forbidden_for_pure = ticked(&row[0]).into_iter().collect();
            doc.pure = allowed;
        } else if row[0].starts_with("facade:") {
            doc.facades = allowed;
        } else {
            panic!(
                "ARCHITECTURE.md rule {:?} is not one this test knows",
                row[0]
            );
        }
    }
    assert!(!doc.may_use.is_empty() && !doc.pure.is_empty() && !doc.facades.is_empty());
    doc
}

/// A workspace member as cargo sees it.
struct Member {
    /// Folder relative to the workspace root, `/`-separated.
    folder: String,
    /// Names of its normal (non-dev, non-build) dependencies.
    deps: BTreeSet<String>,
}

/// What cargo says.
struct Workspace {
    members: BTreeMap<String, Member>,
    /// Normal-dependency edges of the whole resolved graph, by package name.
    graph: BTreeMap<String, BTreeSet<String>>,
}

fn metadata() -> Workspace {
    let out = Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1"])
        .current_dir(root())
        .output()
        .expect("run cargo metadata");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: Value = serde_json::from_slice(&out.stdout).expect("cargo metadata JSON");
    let root_dir = PathBuf::from(m["workspace_root"].as_str().expect("workspace_root"));
    let member_ids: BTreeSet<&str> = m["workspace_members"]
        .as_array()
        .expect("workspace_members")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    let mut members = BTreeMap::new();
    let mut names = BTreeMap::new();
    for p in m["packages"].as_array().expect("packages") {
        let id = p["id"].as_str().expect("id");
        let name = p["name"].as_str().expect("name").to_string();
        names.insert(id.to_string(), name.clone());
        if !member_ids.contains(id) {
            continue;
        }
        let manifest = PathBuf::from(p["manifest_path"].as_str().expect("manifest_path"));
        let folder = manifest
            .parent()
            .and_then(|d| d.strip_prefix(&root_dir).ok())
            .expect("member inside the workspace")
            .to_string_lossy()
            .replace('\\', "/");
        let deps = p["dependencies"]
            .as_array()
            .expect("dependencies")
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().expect("dependency name").to_string())
            .collect();
        members.insert(name, Member { folder, deps });
    }
    for folder in OUTSIDE_WORKSPACES {
        members.extend(outside_members(folder));
    }
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for node in m["resolve"]["nodes"].as_array().expect("resolve.nodes") {
        let from = names[node["id"].as_str().expect("node id")].clone();
        for d in node["deps"].as_array().expect("node deps") {
            let normal = d["dep_kinds"]
                .as_array()
                .is_some_and(|k| k.iter().any(|k| k["kind"].is_null()));
            if normal {
                let to = names[d["pkg"].as_str().expect("dep pkg")].clone();
                graph.entry(from.clone()).or_default().insert(to);
            }
        }
    }
    Workspace { members, graph }
}

/// The packages of the workspace in `folder` (relative to the repository) and their normal
/// dependencies, from `cargo metadata --no-deps` (no registry needed).
fn outside_members(folder: &str) -> BTreeMap<String, Member> {
    let out = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--no-deps",
            "--offline",
            "--format-version",
            "1",
        ])
        .current_dir(root().join(folder))
        .output()
        .expect("run cargo metadata");
    assert!(
        out.status.success(),
        "cargo metadata in {folder} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: Value = serde_json::from_slice(&out.stdout).expect("cargo metadata JSON");
    m["packages"]
        .as_array()
        .expect("packages")
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .expect("dependencies")
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().expect("dependency name").to_string())
                .collect();
            let name = p["name"].as_str().expect("name").to_string();
            let member = Member {
                folder: folder.to_string(),
                deps,
            };
            (name, member)
        })
        .collect()
}

/// Every package reachable from `from` through normal dependencies.
fn reachable(graph: &BTreeMap<String, BTreeSet<String>>, from: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut stack = vec![from.to_string()];
    while let Some(p) = stack.pop() {
        for d in graph.get(&p).into_iter().flatten() {
            if seen.insert(d.clone()) {
                stack.push(d.clone());
            }
        }
    }
    seen
}

/// A workspace crate as the table writes it: `cafm-model` → `model`, `cafm` → `cafm`.
fn short(package: &str) -> String {
    package.strip_prefix("cafm-").unwrap_or(package).to_string()
}

fn list(s: &BTreeSet<String>) -> String {
    s.iter().cloned().collect::<Vec<_>>().join(", ")
}

#[test]
fn the_crates_table_lists_every_crate_with_its_real_dependencies() {
    let doc = read_doc();
    let ws = metadata();
    let mut problems = Vec::new();
    for (package, member) in &ws.members {
        let Some(row) = doc.crates.get(package) else {
            problems.push(format!(
                "{package} ({}) has no row in the crates table",
                member.folder
            ));
            continue;
        };
        if row.folder != member.folder {
            problems.push(format!(
                "{package}: folder is {}, the table says {}",
                member.folder, row.folder
            ));
        }
        let real: BTreeSet<String> = member
            .deps
            .iter()
            .filter_map(|d| {
                if ws.members.contains_key(d) {
                    Some(short(d))
                } else {
                    doc.may_use.contains_key(d).then(|| d.clone())
                }
            })
            .collect();
        if real != row.deps {
            problems.push(format!(
                "{package}: depends on [{}], the table says [{}]",
                list(&real),
                list(&row.deps)
            ));
        }
    }
    // A row for a crate not (yet) in this workspace is allowed: a crate another branch adds
    // can be described before it lands. Every row's kind must be a known one.
    for (package, row) in &doc.crates {
        if !KINDS.contains(&row.kind.as_str()) {
            problems.push(format!("{package}: unknown kind {:?}", row.kind));
        }
    }
    assert!(
        problems.is_empty(),
        "ARCHITECTURE.md is out of date:\n{}",
        problems.join("\n")
    );
}

#[test]
fn governed_external_crates_appear_only_where_allowed() {
    let doc = read_doc();
    let ws = metadata();
    let mut problems = Vec::new();
    for (package, member) in &ws.members {
        for d in &member.deps {
            if let Some(allowed) = doc.may_use.get(d)
                && !allowed.contains(package)
            {
                problems.push(format!(
                    "{package} depends on {d}, which ARCHITECTURE.md allows only in {}",
                    list(allowed)
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn pure_crates_never_reach_file_formats() {
    let doc = read_doc();
    let ws = metadata();
    let mut problems = Vec::new();
    for package in &doc.pure {
        if !ws.members.contains_key(package) {
            problems.push(format!("pure crate {package} is not in the workspace"));
            continue;
        }
        let reach = reachable(&ws.graph, package);
        for f in doc.forbidden_for_pure.intersection(&reach) {
            problems.push(format!(
                "pure crate {package} depends, directly or not, on {f}"
            ));
        }
    }
    // The rule's list and the table's kinds agree.
    for (package, row) in &doc.crates {
        if (row.kind == "pure") != doc.pure.contains(package) {
            problems.push(format!(
                "{package}: kind {} in the table, but the pure rule {} it",
                row.kind,
                if doc.pure.contains(package) {
                    "lists"
                } else {
                    "does not list"
                }
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_facade_only_re_exports() {
    let doc = read_doc();
    let ws = metadata();
    for package in &doc.facades {
        let member = &ws.members[package];
        for d in &member.deps {
            assert!(
                ws.members.contains_key(d),
                "the facade {package} depends on the external crate {d}: logic belongs in a sub-crate"
            );
        }
        let src = root().join(&member.folder).join("src");
        let files: Vec<String> = std::fs::read_dir(&src)
            .expect("facade src/")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(files, ["lib.rs"], "{package}: src/ holds more than lib.rs");
        let text = std::fs::read_to_string(src.join("lib.rs")).expect("facade lib.rs");
        assert_eq!(
            re_export_violations(&text),
            Vec::<String>::new(),
            "{package} src/lib.rs"
        );
    }
}

/// The lines of a facade's `lib.rs` that are neither comments nor part of a `pub use …;`
/// item (inside `pub mod prelude { … }` or not).
fn re_export_violations(text: &str) -> Vec<String> {
    let mut in_use = false;
    let mut bad = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with("//") {
            continue;
        }
        let starts_use = l.starts_with("pub use ");
        // A re-export behind a cargo feature (`render`) is still only a re-export.
        let feature_gate = l.starts_with("#[cfg(feature = \"") && l.ends_with("\")]");
        if !(in_use || starts_use || feature_gate || l == "pub mod prelude {" || l == "}") {
            bad.push(format!("line {}: {l}", i + 1));
        }
        if starts_use || in_use {
            in_use = !l.ends_with(';');
        }
    }
    bad
}

/// The checks can fail: made-up inputs that break each rule are caught.
#[test]
fn the_checks_catch_violations() {
    let graph = BTreeMap::from([
        (
            "cafm-fit".to_string(),
            BTreeSet::from(["cafm-model".to_string()]),
        ),
        (
            "cafm-model".to_string(),
            BTreeSet::from(["cafm-mesh".to_string()]),
        ),
        (
            "cafm-mesh".to_string(),
            BTreeSet::from(["gltf".to_string()]),
        ),
    ]);
    let reach = reachable(&graph, "cafm-fit");
    assert!(reach.contains("cafm-mesh") && reach.contains("gltf"));
    assert_eq!(ticked("may use `a`, `b` (x)"), ["a", "b"]);
    assert_eq!(short("cafm-model"), "model");
    assert_eq!(short("cafm"), "cafm");
    let facade = "//! docs\npub use a as b;\npub use c::{\n    D, E,\n};\nfn logic() {}\npub mod prelude {\n    pub use x::Y;\n}\n";
    assert_eq!(re_export_violations(facade), ["line 6: fn logic() {}"]);
    let gated = "#[cfg(feature = \"render\")]\npub use r as render;\n#[cfg(test)]\nmod t {}\n";
    assert_eq!(
        re_export_violations(gated),
        ["line 3: #[cfg(test)]", "line 4: mod t {}"]
    );
    let doc = "## Crates\n\n| a | b |\n| --- | --- |\n| `x` | 1 |\n| `y` | 2 |\n\nafter\n";
    assert_eq!(table(doc, "## Crates").len(), 2);
}
