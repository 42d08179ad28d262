//! What `cargo xtask build-model` assembles for each model: its spec, the compiled model and the
//! tables the model's README shows, so that the tables are written from what was built.

use std::collections::BTreeMap;

use manus::anatomy::{AnatomySpec, Model};

use crate::model::passive;

/// What `assemble` makes: the spec, its compiled model and the tables the README shows.
pub(crate) struct Assembled {
    pub spec: AnatomySpec,
    pub model: Model,
    pub roles: BTreeMap<String, String>,
    pub spans: Vec<Vec<String>>,
    pub calibration: Vec<CalibrationRow>,
    pub strain_rows: Vec<StrainRow>,
    pub intrinsic_arms: Vec<ArmRow>,
    pub inertia_rows: Vec<InertiaRow>,
    pub notes: Vec<String>,
    pub fdp_rows: Vec<FdpRow>,
    pub double_count: Vec<passive::DoubleCountRow>,
    pub lumbrical_rows: Vec<LumbricalRow>,
}

/// (muscle, PCSA [cm^2], f_max [N], l0 [m], lts [m], pennation [deg], L at neutral [m]).
pub(crate) type LumbricalRow = (String, f64, f64, f64, f64, f64, f64);

/// (muscle, normalised fibre length before, after, tendon slack length before, after [m]).
pub(crate) type FdpRow = (String, f64, f64, f64, f64);

/// (muscle, DoF, hand38 moment arm, MS-Human-700 moment arm) [m].
pub(crate) type ArmRow = (String, String, f64, f64);

/// One row per intrinsic muscle: (name, L neutral, L min, L max, l0, lts, rule branch).
pub(crate) type CalibrationRow = (String, f64, f64, f64, f64, f64, &'static str);

/// The DoF each muscle spans (nonzero moment arm at neutral or at a sweep end), and the strain
/// range over the single-DoF sweeps (9 angles each, at full activation).
/// (muscle, least strain, greatest strain) over the sweeps.
pub(crate) type StrainRow = (String, f64, f64);

/// One row per body with mass: (body, segment, mass, com in body frame, principal moments).
pub(crate) type InertiaRow = (String, String, f64, [f64; 3], [f64; 3]);
