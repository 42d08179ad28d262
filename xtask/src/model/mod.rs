//! `cargo xtask build-model`: hand38 and hand42 built from the vendored MyoArm and
//! `../shared/data` (`build`), with the extensor mechanism (`hood`), the finger joints' passive
//! elements (`passive`) and the README's tables against the literature (`tables`).

pub mod assembled;
pub mod build;
pub mod hood;
pub mod passive;
pub mod posture;
pub mod tables;
