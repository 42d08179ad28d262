//! Criterion group `inverse_dynamics`: one frame of recursive Newton-Euler (after forward
//! kinematics, which is timed separately in the `kinematics` group) on the default model and
//! on MyoArm's 24 DoF, at a mid-range posture with nonzero velocities and accelerations.
//!
//! Run: `cargo bench -p manus-kinematics --bench inverse_dynamics`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use manus_anatomy::mjcf::{import_file, MjcfOptions};
use manus_anatomy::{compile, Model};
use manus_kinematics::{forward, inverse_dynamics, DynamicsData, KinematicsData, DEFAULT_GRAVITY};
use nalgebra::Vector3;

fn myoarm24() -> Model {
    let keep = manus_anatomy::HAND24_DOFS;
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/mjcf/myoarm/myoarm_manus.xml");
    let options = MjcfOptions {
        keep_joints: Some(keep.iter().map(|s| s.to_string()).collect()),
        ..MjcfOptions::default()
    };
    compile(&import_file(&path, &options).expect("vendored MJCF").spec).expect("compiles")
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("inverse_dynamics");
    for (name, model) in [
        ("default_model", manus_anatomy::default_model()),
        ("myoarm_24dof", myoarm24()),
    ] {
        let mut kin = KinematicsData::new(&model);
        let mut dy = DynamicsData::new(&model);
        let q: Vec<f64> = model
            .joint_range()
            .iter()
            .map(|[lo, hi]| 0.5 * (lo + hi))
            .collect();
        let qd = vec![0.7; model.n_dof()];
        let qdd = vec![-3.0; model.n_dof()];
        let g = Vector3::from(DEFAULT_GRAVITY);
        forward(&model, &mut kin, &q).expect("posture fits");
        group.bench_function(
            BenchmarkId::new("rnea", format!("{name} ({} dof)", model.n_dof())),
            |b| {
                b.iter(|| {
                    inverse_dynamics(
                        &model,
                        &kin,
                        &mut dy,
                        std::hint::black_box(&qd),
                        &qdd,
                        &g,
                        &[],
                    )
                    .expect("fits");
                    std::hint::black_box(dy.torque()[0])
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
