//! docs/ARCHITECTURE.md is kept true: its layer table is the workspace's dependency graph (as
//! `cargo metadata` reads it), its floor table lists exactly the facade's modules, and no
//! module of the facade imports from a floor above its own or (below `present/`) the union
//! error.

mod support;

use support::repo;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn architecture() -> String {
    std::fs::read_to_string(repo().join("docs/ARCHITECTURE.md")).unwrap()
}

/// The rows of the markdown table that follows `heading` (cells trimmed, header and rule left
/// out).
fn table_after(text: &str, heading: &str) -> Vec<Vec<String>> {
    let start = text
        .find(heading)
        .unwrap_or_else(|| panic!("no `{heading}`"));
    text[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

/// Names in backticks in `cell`, or the comma-separated words of a cell without any.
fn names(cell: &str) -> BTreeSet<String> {
    let ticked: BTreeSet<String> = cell
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|s| s.split_whitespace().next().unwrap_or("").to_string())
        .collect();
    if !ticked.is_empty() {
        return ticked;
    }
    cell.split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty() && s != "none")
        .collect()
}

#[test]
fn the_layer_table_is_the_workspace_dependency_graph() {
    let out = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut actual: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for p in meta["packages"].as_array().unwrap() {
        let deps = p["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().unwrap().to_string())
            .filter(|n| n.starts_with("manus"))
            .collect();
        actual.insert(p["name"].as_str().unwrap().to_string(), deps);
    }
    // The Python module is not a workspace member: its manifest says what it depends on.
    let py = std::fs::read_to_string(repo().join("crates/manus-py/Cargo.toml")).unwrap();
    let py_deps = py
        .lines()
        .filter_map(|l| l.split_once('=').map(|(k, _)| k.trim()))
        .filter(|k| k.starts_with("manus") && !k.contains('"'))
        .map(str::to_string)
        .collect();
    actual.insert("manus-py".into(), py_deps);
    let doc = architecture();
    let table: BTreeMap<String, BTreeSet<String>> = table_after(&doc, "## Layers")
        .iter()
        .map(|row| {
            let krate = names(&row[1]).into_iter().next().unwrap();
            (krate, names(&row[2]))
        })
        .collect();
    assert_eq!(
        table, actual,
        "docs/ARCHITECTURE.md's layer table against cargo metadata"
    );
}

/// The facade's floors, lowest first, as the floor table names them.
const FLOORS: [&str; 5] = ["input", "sim", "output", "study", "present"];

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out
}

#[test]
fn the_floor_table_lists_every_module_of_the_facade() {
    let src = repo().join("crates/manus/src");
    let doc = architecture();
    for row in table_after(&doc, "### The facade's floors") {
        let floor = row[0].trim_matches('`').trim_end_matches('/');
        if !FLOORS.contains(&floor) {
            continue;
        }
        let listed = names(&row[2]);
        let present: BTreeSet<String> = std::fs::read_dir(src.join(floor))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "rs"))
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .filter(|n| n != "mod")
            .collect();
        assert_eq!(listed, present, "floor `{floor}/` in docs/ARCHITECTURE.md");
    }
}

#[test]
fn no_module_imports_from_a_floor_above_its_own() {
    let src = repo().join("crates/manus/src");
    for (level, floor) in FLOORS.iter().enumerate() {
        for file in rust_files(&src.join(floor)) {
            let text = std::fs::read_to_string(&file).unwrap();
            // Tests may use anything (a test of the sink builds a frame from the simulator).
            let code = text.split("#[cfg(test)]").next().unwrap();
            let code: String = code
                .lines()
                .filter(|l| !l.trim_start().starts_with("//"))
                .collect::<Vec<_>>()
                .join("\n");
            for above in &FLOORS[level + 1..] {
                assert!(
                    !code.contains(&format!("crate::{above}::")),
                    "{} uses crate::{above}, a floor above `{floor}/`",
                    file.display()
                );
            }
            if *floor != "present" {
                for union in ["crate::Error", "crate::error::"] {
                    assert!(
                        !code.contains(union),
                        "{} uses {union}: below present/, modules return their own errors",
                        file.display()
                    );
                }
            }
        }
    }
}
