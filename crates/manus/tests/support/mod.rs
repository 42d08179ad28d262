//! What the facade's tests share: the `manus` binary run with arguments, the repository's root,
//! a movement simulated on a model. Each test file uses some of these (hence `dead_code`
//! allowed: a helper one file does not call is not dead in the others).
#![allow(dead_code)]

pub mod browser;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use manus::anatomy::Model;
use manus::input::motions::{self, TableOptions};
use manus::sim::simulate::{SimConfig, Simulator, Trial};

/// `manus args`, run to its end (the binary `cargo test` built).
pub fn manus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_manus"))
        .args(args)
        .output()
        .expect("run manus")
}

/// Bytes of a command's output as text.
pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The repository's root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The built-in or file movement `motion` simulated on `model` with `config`.
pub fn trial(model: &Model, motion: &str, config: SimConfig) -> Trial {
    let t = motions::load(motion, model, TableOptions::default()).unwrap();
    Simulator::new(model.clone(), config)
        .unwrap()
        .run(&t)
        .unwrap()
}
