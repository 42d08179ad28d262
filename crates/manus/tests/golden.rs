//! The built-in movements' result files, byte for byte: `manus simulate --motion NAME` for each
//! of the five, every file's length and FNV-1a digest against `fixtures/golden/outputs.txt`.
//! `summary.json` is compared without its `latency` (wall time, the one part of a result set
//! that differs from run to run).
//!
//! A restructuring must leave these unchanged. A change meant to move results writes the file
//! anew and says so in its commit:
//! `MANUS_BLESS=1 cargo test -p manus --test golden` (fixtures/golden/README.md).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const MOVEMENTS: [&str; 5] = [
    "open-close",
    "pinch",
    "writing",
    "shaving",
    "thumb-extension",
];

/// FNV-1a, 64 bits: a digest that needs no dependency and changes with any byte.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// A result file's bytes as compared: `summary.json` re-serialised without `latency`.
fn compared_bytes(path: &Path) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap();
    if path.file_name().is_some_and(|n| n == "summary.json") {
        let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        let removed = v.as_object_mut().unwrap().remove("latency");
        assert!(removed.is_some(), "{}: no `latency` object", path.display());
        return serde_json::to_vec_pretty(&v).unwrap();
    }
    bytes
}

/// `movement/file` -> "length digest" for every file of the five result folders.
fn digests(tmp: &Path) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for m in MOVEMENTS {
        let dir = tmp.join(m);
        let run = Command::new(env!("CARGO_BIN_EXE_manus"))
            .args(["simulate", "--motion", m, "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "manus simulate --motion {m}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        for f in files {
            let bytes = compared_bytes(&f);
            let name = f.file_name().unwrap().to_string_lossy().into_owned();
            out.insert(
                format!("{m}/{name}"),
                format!("{} {:016x}", bytes.len(), fnv1a(&bytes)),
            );
        }
    }
    out
}

#[test]
fn the_built_in_movements_write_the_same_bytes() {
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/golden/outputs.txt");
    let tmp = std::env::temp_dir().join(format!("manus-golden-{}", std::process::id()));
    let now = digests(&tmp);
    let _ = std::fs::remove_dir_all(&tmp);
    if std::env::var_os("MANUS_BLESS").is_some() {
        let text: String = now.iter().map(|(k, v)| format!("{k} {v}\n")).collect();
        std::fs::write(&golden, text).unwrap();
        return;
    }
    let text = std::fs::read_to_string(&golden).unwrap();
    let expected: BTreeMap<String, String> = text
        .lines()
        .map(|l| {
            let (k, v) = l.split_once(' ').unwrap();
            (k.to_string(), v.to_string())
        })
        .collect();
    let mut differ = Vec::new();
    for k in expected.keys().chain(now.keys()) {
        if expected.get(k) != now.get(k) && !differ.contains(k) {
            differ.push(k.clone());
        }
    }
    assert!(
        differ.is_empty(),
        "result files differ from fixtures/golden/outputs.txt (length digest): {}\n\
         a change meant to move results: MANUS_BLESS=1 cargo test -p manus --test golden",
        differ
            .iter()
            .map(|k| format!(
                "{k}: {} now, {} before",
                now.get(k).map_or("absent", String::as_str),
                expected.get(k).map_or("absent", String::as_str)
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
}

#[test]
fn the_digest_changes_with_any_byte() {
    // FNV-1a's published test vectors (the empty input is the offset basis).
    assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_ne!(fnv1a(b"ab"), fnv1a(b"ba"));
}
