//! The exit-code table of docs/reliability.md, run row by row: each row's command (from the
//! repository root) must exit with the row's code and print the row's text on stderr. The
//! table is the documentation, and this test keeps it true.

use std::path::Path;
use std::process::Command;

#[test]
fn every_row_of_the_exit_code_table_holds() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let doc = std::fs::read_to_string(repo.join("docs/reliability.md")).unwrap();
    let table = doc
        .split("<!-- exit-codes:begin -->")
        .nth(1)
        .and_then(|rest| rest.split("<!-- exit-codes:end -->").next())
        .expect("docs/reliability.md has the exit-code table between its markers");
    let out_dir = std::env::temp_dir().join(format!("manus-exit-codes-{}", std::process::id()));
    // A folder of someone's own files, which `--out` must refuse to replace.
    let foreign = out_dir.join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("thesis.tex"), "my own file").unwrap();
    let mut rows = 0;
    for line in table
        .lines()
        .filter(|l| l.starts_with("| ") && l.contains('`'))
    {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // | class | command | exit | stderr says |
        let (class, command, code, says) = (cells[1], cells[2], cells[3], cells[4]);
        let command = command
            .trim_matches('`')
            .replace("FOREIGN", foreign.to_str().unwrap())
            .replace("OUT", out_dir.join("out").to_str().unwrap());
        let says = says.trim_matches('`');
        let mut words = command.split_whitespace();
        assert_eq!(words.next(), Some("manus"), "{class}: {command}");
        let args: Vec<&str> = words.collect();
        let out = Command::new(env!("CARGO_BIN_EXE_manus"))
            .args(&args)
            .current_dir(&repo)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(code.parse::<i32>().unwrap()),
            "{class}: `{command}`: {stderr}"
        );
        assert!(stderr.contains(says), "{class}: `{command}` said: {stderr}");
        rows += 1;
    }
    assert!(rows >= 15, "only {rows} rows read");
    assert!(foreign.join("thesis.tex").exists());
    let _ = std::fs::remove_dir_all(&out_dir);
}
