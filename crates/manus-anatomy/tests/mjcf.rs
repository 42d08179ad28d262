//! MJCF import: the supported subset, its defaults and units, and its errors.

use std::path::PathBuf;

use manus_anatomy::mjcf::{import_file, MjcfError, MjcfOptions};
use manus_anatomy::{compile, Inertial, PathElement, Shape};

/// Writes `files` (name, text) into a fresh folder and returns the path of the first.
fn write(tag: &str, files: &[(&str, &str)]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("manus-mjcf-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text) in files {
        let path = dir.join(name);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }
    dir.join(files[0].0)
}

const ARM: &str = r#"<mujoco model="arm">
  <compiler angle="degree"/>
  <default>
    <joint damping="0.5"/>
    <default class="finger">
      <joint damping="0.05" range="0 90"/>
      <geom type="cylinder"/>
    </default>
  </default>
  <worldbody>
    <body name="upper" pos="0 0 1">
      <site name="origin" pos="0 0.02 0"/>
      <body name="fore" pos="0 0 -0.3" euler="90 0 0" childclass="finger">
        <inertial pos="0 0 -0.1" mass="1.2" diaginertia="0.01 0.01 0.002"/>
        <joint name="elbow" axis="1 0 0"/>
        <geom name="pulley" size="0.01 0.02" pos="0 0 0"/>
        <geom name="skin" type="capsule" size="0.02 0.1"/>
        <site name="insertion" pos="0 0.01 -0.05"/>
        <site name="side" pos="0 0.05 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="flexor_tendon">
      <site site="origin"/>
      <geom geom="pulley" sidesite="side"/>
      <site site="insertion"/>
    </spatial>
    <spatial name="ligament"><site site="origin"/><site site="insertion"/></spatial>
  </tendon>
  <actuator>
    <muscle name="flexor" tendon="flexor_tendon" force="300" lengthrange="0.3 0.33"/>
    <motor name="motor" joint="elbow"/>
  </actuator>
</mujoco>"#;

#[test]
fn imports_bodies_joints_sites_wraps_and_muscles_with_defaults_and_units() {
    let path = write("arm", &[("arm.xml", ARM)]);
    let import = import_file(&path, &MjcfOptions::default()).unwrap();
    let spec = &import.spec;
    assert_eq!(spec.name, "arm");
    let names: Vec<&str> = spec.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["world", "upper", "fore"]);
    // euler="90 0 0" in degrees: a quarter turn about x.
    let q = spec.bodies[2].quat;
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert!((q[0] - h).abs() < 1e-12 && (q[1] - h).abs() < 1e-12 && q[2].abs() < 1e-12);
    // The class `finger` (childclass of `fore`) overrides main's damping and gives a range in
    // degrees.
    let elbow = &spec.joints[0];
    assert_eq!(elbow.damping, Some(0.05));
    assert!((elbow.range[1] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    // The default geom type of the class makes `pulley` a cylinder; the capsule is not modelled.
    assert_eq!(spec.surfaces.len(), 1);
    assert_eq!(
        spec.surfaces[0].shape,
        Shape::Cylinder {
            radius: 0.01,
            half_length: 0.02
        }
    );
    assert!(matches!(
        spec.bodies[2].inertial,
        Some(Inertial::Principal { mass, .. }) if mass == 1.2
    ));
    // The muscle: MuJoCo's length normalisation, range 0.75..1.05 by default.
    let m = &spec.muscles[0];
    assert_eq!(m.f_max, 300.0);
    let l0 = 0.03 / 0.3;
    assert!((m.optimal_fiber_length - l0).abs() < 1e-12);
    assert!((m.tendon_slack_length - (0.3 - 0.75 * l0)).abs() < 1e-12);
    assert_eq!(
        m.path[1],
        PathElement::Wrap {
            surface: "pulley".into(),
            side: Some("side".into())
        }
    );
    // Everything left out is listed.
    let warnings = import.warnings.join("\n");
    assert!(warnings.contains("ligament"), "{warnings}");
    assert!(warnings.contains("capsule geom"), "{warnings}");
    assert!(warnings.contains("motor"), "{warnings}");
    assert!(warnings.contains("ia = 1"), "{warnings}");
    compile(spec).unwrap();
}

#[test]
fn locked_joints_disappear_and_root_selects_a_subtree() {
    let path = write("lock", &[("arm.xml", ARM)]);
    let locked = import_file(
        &path,
        &MjcfOptions {
            lock: vec![("elbow".into(), 0.5)],
            ..MjcfOptions::default()
        },
    )
    .unwrap();
    assert!(locked.spec.joints.is_empty());
    let sub = import_file(
        &path,
        &MjcfOptions {
            root: Some("fore".into()),
            ..MjcfOptions::default()
        },
    )
    .unwrap();
    assert_eq!(sub.spec.bodies.len(), 1);
    assert!(sub.spec.bodies[0].parent.is_none());
    // `origin` is on `upper`, outside the subtree: the muscle cannot be imported.
    assert!(sub.spec.muscles.is_empty());
    assert!(sub.warnings.iter().any(|w| w.contains("flexor_tendon")));
}

#[test]
fn includes_resolve_and_errors_name_the_element_and_line() {
    let top = r#"<mujoco model="inc">
  <include file="parts/body.xml"/>
</mujoco>"#;
    let body = r#"<mujocoinclude>
  <worldbody>
    <body name="b">
      <joint name="slider" type="slide"/>
    </body>
  </worldbody>
</mujocoinclude>"#;
    let path = write("inc", &[("top.xml", top), ("parts/body.xml", body)]);
    match import_file(&path, &MjcfOptions::default()) {
        Err(MjcfError::Element {
            path,
            line,
            message,
            ..
        }) => {
            assert!(path.ends_with("parts/body.xml"), "{}", path.display());
            assert_eq!(line, 4);
            assert!(
                message.contains("slider") && message.contains("slide"),
                "{message}"
            );
        }
        other => panic!("expected an element error, got {other:?}"),
    }

    let missing = write(
        "missing",
        &[("top.xml", r#"<mujoco><include file="nope.xml"/></mujoco>"#)],
    );
    let err = import_file(&missing, &MjcfOptions::default()).unwrap_err();
    assert!(err.to_string().contains("nope.xml"), "{err}");

    let bad_number = write(
        "num",
        &[(
            "top.xml",
            "<mujoco>\n<worldbody>\n<body name=\"b\" pos=\"0 x 0\"/>\n</worldbody>\n</mujoco>",
        )],
    );
    let err = import_file(&bad_number, &MjcfOptions::default()).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains(":3:") && text.contains("`pos`") && text.contains("`x`"),
        "{text}"
    );

    // Found by `cargo xtask fuzz mjcf`: a NaN range reached 0.clamp(NaN, max) and panicked.
    // Every number of an MJCF file must be finite.
    let nan_range = write(
        "nan",
        &[(
            "top.xml",
            "<mujoco>\n<worldbody>\n<body name=\"b\">\n<joint name=\"j\" axis=\"1 0 0\" range=\"nan 90\"/>\n</body>\n</worldbody>\n</mujoco>",
        )],
    );
    let err = import_file(&nan_range, &MjcfOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("`range`") && err.to_string().contains("not a finite number"),
        "{err}"
    );

    // Also found by the fuzzer: an inverted range reached the same clamp.
    let inverted = write(
        "inverted",
        &[(
            "top.xml",
            "<mujoco>\n<worldbody>\n<body name=\"b\">\n<joint name=\"j\" axis=\"1 0 0\" range=\"1 -1\"/>\n</body>\n</worldbody>\n</mujoco>",
        )],
    );
    let err = import_file(&inverted, &MjcfOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("minimum above its maximum"),
        "{err}"
    );

    let not_xml = write("xml", &[("top.xml", "<mujoco><worldbody></mujoco>")]);
    assert!(matches!(
        import_file(&not_xml, &MjcfOptions::default()),
        Err(MjcfError::Xml { .. })
    ));

    let unknown = import_file(
        &write("opt", &[("arm.xml", ARM)]),
        &MjcfOptions {
            lock: vec![("wrist".into(), 0.0)],
            ..MjcfOptions::default()
        },
    );
    assert!(matches!(unknown, Err(MjcfError::UnknownOption { .. })));
}

#[test]
fn myoarm_imports_with_every_omission_listed() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/mjcf/myoarm/myoarm_manus.xml");
    let import = import_file(&path, &MjcfOptions::default()).unwrap();
    let model = compile(&import.spec).unwrap();
    // All 38 MuJoCo joints of MyoArm (shoulder included) and its 63 tendon muscles.
    assert_eq!(model.n_dof(), 38);
    assert_eq!(model.n_muscles(), 63);
    let warnings = import.warnings.join("\n");
    for listed in ["mesh geom", "<equality> section", "ligament", "ia = 1"] {
        assert!(
            warnings.contains(listed),
            "no warning about {listed}:\n{warnings}"
        );
    }
}

/// Mesh geoms get MuJoCo's mass properties: fixtures/mjcf/meshes/meshes.xml (an L-shaped,
/// non-convex mesh in MuJoCo's four inertia variants, the convex hull's from qhull in MuJoCo, scaled and moved, with a geom mass or density,
/// an unnamed asset, beside a box) imported and compiled equals MuJoCo 4.0.1's body_mass,
/// body_ipos and inertia tensor (body_iquat x body_inertia) from meshes_mujoco.json
/// (tools/fixtures/mesh_inertia.py). Both read the same f32 vertices: masses and centres
/// agree to rounding (1e-9 relative, 1e-12 m); the tensors to 1e-7 of their norm, what
/// MuJoCo's iterative eigen-decomposition (mjuu_eig3) leaves in body_iquat (measured 3.9e-9).
#[test]
fn mesh_geoms_get_mujocos_mass_centre_and_inertia() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/mjcf/meshes");
    let import = import_file(&dir.join("meshes.xml"), &MjcfOptions::default()).unwrap();
    assert!(
        !import
            .warnings
            .iter()
            .any(|w| w.contains("left out of the body's mass")),
        "{:?}",
        import.warnings
    );
    let model = compile(&import.spec).unwrap();
    let text = std::fs::read_to_string(dir.join("meshes_mujoco.json")).unwrap();
    let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
    let bodies = reference["bodies"].as_object().unwrap();
    assert_eq!(bodies.len(), 10);
    let v3 = |x: &serde_json::Value| {
        let a: Vec<f64> = x
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        nalgebra::Vector3::new(a[0], a[1], a[2])
    };
    let mut worst = 0.0f64;
    for (name, b) in bodies {
        let i = model
            .body_name()
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no body {name}"));
        let mass = b["mass"].as_f64().unwrap();
        assert!(
            (model.body_mass()[i] - mass).abs() <= 1e-9 * mass,
            "{name}: mass {} vs MuJoCo's {mass}",
            model.body_mass()[i]
        );
        let com = v3(&b["ipos"]);
        assert!(
            (model.body_com()[i] - com).norm() <= 1e-12,
            "{name}: centre of mass {} vs {com}",
            model.body_com()[i]
        );
        let q: Vec<f64> = b["iquat"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[0], q[1], q[2], q[3],
        ))
        .to_rotation_matrix()
        .into_inner();
        let tensor = r * nalgebra::Matrix3::from_diagonal(&v3(&b["inertia"])) * r.transpose();
        let scale = tensor.norm();
        worst = worst.max((model.body_inertia()[i] - tensor).norm() / scale);
        assert!(
            (model.body_inertia()[i] - tensor).norm() <= 1e-7 * scale,
            "{name}: inertia {} vs MuJoCo's {tensor}",
            model.body_inertia()[i]
        );
    }
    eprintln!(
        "mesh inertia tensors against MuJoCo's: largest difference {worst:.1e} of their norm"
    );
    // The variants differ on this mesh (legacy overcounts the non-convex corner, a shell's mass
    // is its area's): the comparison tells them apart.
    let mass = |n: &str| bodies[n]["mass"].as_f64().unwrap();
    assert!(mass("default") > 1.1 * mass("exact"));
    assert!(mass("convex") > 1.4 * mass("exact"));
    assert_eq!(mass("default"), mass("legacy"));
}

#[test]
fn a_missing_or_unreadable_mesh_file_leaves_the_geom_out_with_a_warning_naming_it() {
    let stl = std::fs::read(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/mjcf/meshes/ell.stl"),
    )
    .unwrap();
    let file = write(
        "meshes",
        &[(
            "m.xml",
            r#"<mujoco><compiler meshdir="parts"/><asset>
                <mesh name="gone" file="gone.stl"/><mesh name="obj" file="shape.obj"/>
                <mesh name="broken" file="broken.stl"/><mesh name="fine" file="fine.stl"/></asset>
              <worldbody><body name="b"><joint name="j" axis="0 0 1"/>
                <geom name="g1" type="mesh" mesh="gone"/><geom name="g2" type="mesh" mesh="obj"/>
                <geom name="g3" type="mesh" mesh="broken"/><geom name="g4" type="mesh" mesh="fine"/>
              </body></worldbody></mujoco>"#,
        )],
    );
    let dir = file.parent().unwrap();
    std::fs::create_dir_all(dir.join("parts")).unwrap();
    std::fs::write(dir.join("parts/broken.stl"), b"not a mesh").unwrap();
    std::fs::write(dir.join("parts/fine.stl"), &stl).unwrap();
    // A mesh file that is a device never ends: it is not read.
    #[cfg(unix)]
    let _ = std::os::unix::fs::symlink("/dev/zero", dir.join("parts/gone.stl"));
    let import = import_file(&file, &MjcfOptions::default()).unwrap();
    let warnings = import.warnings.join("\n");
    for (geom, why) in [
        ("g1", "cannot be read"),
        ("g2", "not an STL"),
        ("g3", "not an STL file"),
    ] {
        assert!(
            import
                .warnings
                .iter()
                .any(|w| w.contains(&format!("`{geom}`")) && w.contains(why)),
            "{geom}: {warnings}"
        );
    }
    assert!(!warnings.contains("`g4`"), "{warnings}");
    // The one readable mesh gives the body its (legacy) mass.
    let model = compile(&import.spec).unwrap();
    let b = model.body_name().iter().position(|n| n == "b").unwrap();
    assert!((model.body_mass()[b] - 1000.0 * 1.35874e-5).abs() < 1e-6);
    // A bad `inertia` value is an error naming it.
    let file = write(
        "meshes-bad",
        &[(
            "m.xml",
            r#"<mujoco><asset><mesh name="x" file="x.stl" inertia="solid"/></asset><worldbody/></mujoco>"#,
        )],
    );
    let err = import_file(&file, &MjcfOptions::default()).unwrap_err();
    assert!(err.to_string().contains("inertia=\"solid\""), "{err}");
}
