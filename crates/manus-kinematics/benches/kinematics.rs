//! Criterion group `kinematics`: one frame of forward kinematics + muscle paths (lengths and
//! the full moment-arm matrix), on MyoArm's 24 DoF, on MyoHand, and on the default model.
//!
//! Run: `cargo bench -p manus-kinematics --bench kinematics`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use manus_anatomy::mjcf::{import_file, MjcfOptions};
use manus_anatomy::{compile, Model};
use manus_kinematics::{forward, muscle_paths, KinematicsData};

const MYOARM_DOFS: [&str; 24] = manus_anatomy::HAND24_DOFS;

fn import(file: &str, keep: Option<&[&str]>) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/mjcf/myoarm")
        .join(file);
    let options = MjcfOptions {
        keep_joints: keep.map(|k| k.iter().map(|s| s.to_string()).collect()),
        ..MjcfOptions::default()
    };
    compile(
        &import_file(&path, &options)
            .expect("vendored MJCF imports")
            .spec,
    )
    .expect("compiles")
}

/// Mid-range postures, so that the wraps are in their usual state.
fn mid_range(model: &Model) -> Vec<f64> {
    model
        .joint_range()
        .iter()
        .map(|[lo, hi]| 0.5 * (lo + hi))
        .collect()
}

fn kinematics(c: &mut Criterion) {
    let models = [
        (
            "myoarm_24dof",
            import("myoarm_manus.xml", Some(&MYOARM_DOFS)),
        ),
        ("myohand", import("myohand_manus.xml", None)),
        ("default_model", manus_anatomy::default_model()),
    ];
    let mut group = c.benchmark_group("kinematics");
    for (name, model) in &models {
        let mut data = KinematicsData::new(model);
        let q = mid_range(model);
        let id = format!(
            "{name} ({} dof, {} muscles)",
            model.n_dof(),
            model.n_muscles()
        );
        group.bench_function(BenchmarkId::new("forward+paths", id), |b| {
            b.iter(|| {
                forward(model, &mut data, std::hint::black_box(&q)).expect("posture fits");
                muscle_paths(model, &mut data);
                std::hint::black_box(data.moment_arm()[(0, 0)])
            })
        });
        group.bench_function(BenchmarkId::new("forward", name), |b| {
            b.iter(|| forward(model, &mut data, std::hint::black_box(&q)).expect("posture fits"))
        });
        group.bench_function(BenchmarkId::new("paths", name), |b| {
            b.iter(|| {
                muscle_paths(model, &mut data);
                std::hint::black_box(data.moment_arm()[(0, 0)])
            })
        });
    }
    group.finish();
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
