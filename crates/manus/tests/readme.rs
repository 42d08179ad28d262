//! Every `manus` command line the README and the fixtures' READMEs show (in code blocks or
//! inline code, as `cargo run --release -p manus -- ...`) runs and succeeds, from the
//! repository root, with its output folders moved to a temporary folder.

use std::path::Path;
use std::process::Command;

const PREFIX: &str = "cargo run --release -p manus -- ";

/// The command lines of `text`: code blocks' lines (joined over trailing backslashes) and
/// inline code spans that start with [`PREFIX`].
fn commands(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut joined = String::new();
    for line in text.lines() {
        let line = line.trim();
        if !joined.is_empty() {
            joined.push(' ');
            joined.push_str(line.trim_end_matches('\\').trim());
            if !line.ends_with('\\') {
                out.push(std::mem::take(&mut joined));
            }
            continue;
        }
        if let Some(rest) = line.strip_prefix(PREFIX) {
            if let Some(stripped) = rest.strip_suffix('\\') {
                joined = stripped.trim().to_string();
            } else {
                out.push(rest.to_string());
            }
            continue;
        }
        for span in line.split('`').skip(1).step_by(2) {
            if let Some(rest) = span.strip_prefix(PREFIX) {
                out.push(rest.to_string());
            }
        }
    }
    out
}

#[test]
fn every_command_the_readmes_show_runs() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let tmp = std::env::temp_dir().join(format!("manus-readme-{}", std::process::id()));
    let mut ran = 0;
    for doc in [
        "README.md",
        "fixtures/emg/README.md",
        "fixtures/models/README.md",
    ] {
        let Ok(text) = std::fs::read_to_string(repo.join(doc)) else {
            continue;
        };
        for command in commands(&text) {
            // Output folders and files go to the temporary folder.
            let args: Vec<String> = command
                .split_whitespace()
                .map(|a| {
                    if a.starts_with("out/") || a == "out/" || a.starts_with("tr/") {
                        tmp.join(a).to_string_lossy().into_owned()
                    } else {
                        a.to_string()
                    }
                })
                .collect();
            let out = Command::new(env!("CARGO_BIN_EXE_manus"))
                .args(&args)
                .current_dir(&repo)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{doc}: `manus {command}` failed: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            ran += 1;
        }
    }
    assert!(ran >= 5, "only {ran} commands found");
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn command_lines_are_found_in_blocks_and_inline() {
    let text = "```sh\ncargo run --release -p manus -- a \\\n  b c\n```\nsee `cargo run --release -p manus -- bench` here";
    assert_eq!(commands(text), ["a b c", "bench"]);
}
