//! Every committed fixture: valid models compile, each invalid model reports its one fault.

use std::path::{Path, PathBuf};

use manus_anatomy::{compile, default_model, load, LoadError, PathNode};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/models")
}

#[test]
fn test_models_compile() {
    for name in ["one_hinge", "two_link_finger"] {
        let path = fixtures().join("test").join(format!("{name}.ron"));
        let (spec, model) = load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(model.name(), spec.name);
        assert_eq!(model.n_dof(), spec.joints.len());
        assert_eq!(model.n_muscles(), spec.muscles.len());
    }
}

#[test]
fn default_model_is_hand38_with_the_missions_24_dof_and_38_muscles() {
    let model = default_model();
    assert_eq!(model.name(), "hand38");
    let dofs = manus_anatomy::HAND24_DOFS;
    assert_eq!(model.joint_name(), dofs);
    let roster = [
        "BRD", "ANC", "PT", "PQ", "SUP", "FCR", "PL", "FCU", "ECRL", "ECRB", "ECU", "FDS2", "FDS3",
        "FDS4", "FDS5", "FDP2", "FDP3", "FDP4", "FDP5", "EDC", "EDM", "EIP", "FPL", "APL", "EPB",
        "EPL", "APB", "FPB", "OPP", "ADP", "ADM", "DI1", "DI2", "DI3", "DI4", "PI1", "PI2", "PI3",
    ];
    assert_eq!(model.muscle_name(), roster);
    // EDC: four fingers, shares in proportion to Holzbaur's bellies (48.8, 94.4, 109.2, 39.4 N),
    // each finger's share split over its extensor-mechanism branches (central slip 0.37, each
    // lateral band 0.315: the fit to An 1983, xtask/src/model/hood.rs).
    let edc = model.muscle_id("EDC").unwrap();
    assert_eq!(model.muscle_branches(edc).len(), 12);
    for (n, f) in [2, 3, 4, 5].into_iter().zip([48.8, 94.4, 109.2, 39.4]) {
        let share = |branch: &str| -> f64 {
            model
                .muscle_branches(edc)
                .filter(|k| {
                    model.branch_slip()[k.index()].as_deref()
                        == Some(&format!("finger {n} {branch}"))
                })
                .map(|k| model.branch_share()[k.index()])
                .sum()
        };
        let finger = f / 291.8;
        assert!((share("central slip") - 0.37 * finger).abs() < 1e-12);
        assert!((share("radial band") - 0.315 * finger).abs() < 1e-12);
        assert!((share("ulnar band") - 0.315 * finger).abs() < 1e-12);
    }
    // hand42 is hand38 with the four lumbricals appended.
    let h42 = manus_anatomy::compile(&manus_anatomy::builtin_spec("hand42").unwrap()).unwrap();
    assert_eq!(h42.n_muscles(), 42);
    assert_eq!(&h42.muscle_name()[..38], roster);
    assert_eq!(&h42.muscle_name()[38..], ["LU1", "LU2", "LU3", "LU4"]);
    assert!((model.muscle_f_max()[edc.index()] - 291.8).abs() < 1e-9);
    // Every moving body has de Leva mass; none keeps MyoArm's placeholder 1e-4 kg m^2 inertia.
    for j in model.joint_ids() {
        let b = model.joint_body()[j.index()].index();
        assert!(model.body_mass()[b] > 0.0, "{}", model.body_name()[b]);
        assert!(
            model.body_inertia()[b].max() < 5e-3,
            "{}",
            model.body_name()[b]
        );
    }
    let hand: f64 = model
        .body_ids()
        .filter(|b| !["ulna", "radius", "humerus"].contains(&model.body_name()[b.index()].as_str()))
        .map(|b| model.body_mass()[b.index()])
        .sum();
    assert!((hand - 0.0061 * 75.0).abs() < 1e-9, "hand mass {hand}");
    for m in model.muscle_ids() {
        assert!(!model.muscle_source()[m.index()].is_empty());
    }
}

#[test]
fn compiled_arrays_follow_the_spec() {
    let (_, model) = load(&fixtures().join("test/two_link_finger.ron")).unwrap();
    // Bodies in preorder, parents first.
    assert_eq!(model.body_name(), ["metacarpal", "proximal", "middle"]);
    for b in model.body_ids().skip(1) {
        assert!(model.body_parent()[b.index()].unwrap() < b);
    }
    assert!(model.body_parent()[0].is_none());
    let pip = model.joint_id("pip_flexion").unwrap();
    let middle = model.body_id("middle").unwrap();
    assert_eq!(model.joint_body()[pip.index()], middle);
    assert_eq!(model.body_joints(middle), [pip]);
    assert!((model.joint_damping()[pip.index()] - 0.001).abs() < 1e-15);
    // One branch per muscle, share 1, path of four sites.
    let flexor = model.muscle_id("flexor").unwrap();
    let branches: Vec<_> = model.muscle_branches(flexor).collect();
    assert_eq!(branches.len(), 1);
    assert_eq!(model.branch_share()[branches[0].index()], 1.0);
    let path = model.branch_path(branches[0]);
    assert_eq!(path.len(), 4);
    assert_eq!(
        path[2],
        PathNode::Site(model.site_id("flexor_pulley").unwrap())
    );
    // Principal moments about axes aligned with the body give a diagonal tensor.
    let proximal = model.body_id("proximal").unwrap();
    let inertia = model.body_inertia()[proximal.index()];
    assert!((inertia[(1, 1)] - 1.85e-6).abs() < 1e-18);
    assert!(inertia[(0, 1)].abs() < 1e-20);
    assert!(model.is_ancestor(proximal, middle));
    assert!(!model.is_ancestor(middle, proximal));
}

#[test]
fn stops_compile_into_one_entry_per_end_in_joint_order() {
    use manus_anatomy::{StopEnds, StopSpec};
    let (mut spec, model) = load(&fixtures().join("test/two_link_finger.ron")).unwrap();
    assert!(model.stops().is_empty());
    let stop = |at| {
        Some(StopSpec {
            at,
            source: "test".into(),
            when: None,
        })
    };
    spec.joints[1].stop = stop(StopEnds::Both);
    spec.joints[0].stop = stop(StopEnds::Upper);
    let model = manus_anatomy::compile(&spec).unwrap();
    let ends: Vec<(usize, bool, f64)> = model
        .stops()
        .iter()
        .map(|s| (s.joint.index(), s.lower, s.angle))
        .collect();
    let (r0, r1) = (spec.joints[0].range, spec.joints[1].range);
    assert_eq!(
        ends,
        [(0, false, r0[1]), (1, true, r1[0]), (1, false, r1[1])]
    );
    // Engaged within STOP_BAND of its end (or beyond it), pushing back into the range.
    let lower = &model.stops()[1];
    let at = |q1: f64| [0.0, q1];
    assert!(
        lower.engaged(&at(r1[0])) && lower.engaged(&at(r1[0] + 0.9 * manus_anatomy::STOP_BAND))
    );
    assert!(!lower.engaged(&at(r1[0] + 1.1 * manus_anatomy::STOP_BAND)));
    assert_eq!(
        (lower.direction(), model.stops()[2].direction()),
        (1.0, -1.0)
    );
}

/// A `Held` stop with `when` holds its joint both ways wherever it is, but only while the other
/// joint is at or past the angle; a conditional end stop needs both its end and its condition.
#[test]
fn a_held_stop_holds_its_joint_both_ways_while_its_condition_holds() {
    use manus_anatomy::{StopEnds, StopSpec, StopWhen};
    let (mut spec, _) = load(&fixtures().join("test/two_link_finger.ron")).unwrap();
    let (r0, r1) = (spec.joints[0].range, spec.joints[1].range);
    let at_least = 0.5 * (r1[0] + r1[1]);
    let when = Some(StopWhen {
        joint: spec.joints[1].name.clone(),
        at_least,
    });
    spec.joints[0].stop = Some(StopSpec {
        at: StopEnds::Held,
        source: "test".into(),
        when: when.clone(),
    });
    let model = manus_anatomy::compile(&spec).unwrap();
    let held = model.stops();
    assert_eq!(held.len(), 2);
    assert_eq!((held[0].direction(), held[1].direction()), (1.0, -1.0));
    let mid0 = 0.5 * (r0[0] + r0[1]);
    for s in held {
        assert!(s.held && s.when.map(|(k, a)| (k.index(), a)) == Some((1, at_least)));
        // Anywhere in joint 0's range, once joint 1 reaches the angle; never before.
        for q0 in [r0[0], mid0, r0[1]] {
            assert!(s.engaged(&[q0, at_least]) && s.engaged(&[q0, r1[1]]));
            assert!(!s.engaged(&[q0, at_least - 1e-9]));
        }
    }
    // An end stop with a condition: at its end and with the condition met.
    spec.joints[0].stop = Some(StopSpec {
        at: StopEnds::Lower,
        source: "test".into(),
        when,
    });
    let model = manus_anatomy::compile(&spec).unwrap();
    let lower = &model.stops()[0];
    assert!(lower.engaged(&[r0[0], r1[1]]));
    assert!(!lower.engaged(&[r0[0], r1[0]]) && !lower.engaged(&[mid0, r1[1]]));
}

/// Each way a stop's condition can be wrong is a named fault of the stop's joint.
#[test]
fn a_stop_condition_that_cannot_be_met_or_names_nothing_is_a_fault() {
    use manus_anatomy::{StopEnds, StopSpec, StopWhen};
    let (spec, _) = load(&fixtures().join("test/two_link_finger.ron")).unwrap();
    let (j0, j1) = (spec.joints[0].name.clone(), spec.joints[1].name.clone());
    let r1 = spec.joints[1].range;
    type Case<'a> = (StopEnds, Option<(&'a str, f64)>, &'a str);
    let cases: [Case<'_>; 6] = [
        (StopEnds::Held, None, "without `when`"),
        (
            StopEnds::Held,
            Some(("no_such_joint", 0.0)),
            "not a joint of the model",
        ),
        (StopEnds::Held, Some((&j0, 0.0)), "the stop's own joint"),
        (
            StopEnds::Lower,
            Some((&j1, f64::NAN)),
            "always or never hold",
        ),
        (
            StopEnds::Held,
            Some((&j1, r1[1] + 0.1)),
            "always or never hold",
        ),
        (StopEnds::Held, Some((&j1, r1[0])), "always or never hold"),
    ];
    for (at, when, expect) in cases {
        let mut spec = spec.clone();
        spec.joints[0].stop = Some(StopSpec {
            at,
            source: "test".into(),
            when: when.map(|(joint, at_least)| StopWhen {
                joint: joint.into(),
                at_least,
            }),
        });
        let err = manus_anatomy::compile(&spec).unwrap_err().to_string();
        assert!(
            err.contains(&format!("joint `{j0}`: the stop")) && err.contains(expect),
            "{at:?} {when:?}: {err}"
        );
    }
}

#[test]
fn slips_become_branches_with_the_common_path_first() {
    let text = std::fs::read_to_string(fixtures().join("test/one_hinge.ron")).unwrap();
    let mut spec = manus_anatomy::parse(&text).unwrap();
    let m = &mut spec.muscles[0];
    m.path = vec![manus_anatomy::PathElement::Site("origin".into())];
    m.slips = vec![
        manus_anatomy::SlipSpec {
            name: "a".into(),
            share: 0.25,
            path: vec![manus_anatomy::PathElement::Site("insertion".into())],
        },
        manus_anatomy::SlipSpec {
            name: "b".into(),
            share: 0.75,
            path: vec![manus_anatomy::PathElement::Site("insertion".into())],
        },
    ];
    let model = compile(&spec).unwrap();
    assert_eq!(model.n_branches(), 2);
    assert_eq!(model.n_slips(), 2);
    let b: Vec<_> = model.branch_ids().collect();
    assert_eq!(model.branch_share()[b[1].index()], 0.75);
    assert_eq!(model.branch_slip()[b[0].index()].as_deref(), Some("a"));
    assert_eq!(model.branch_path(b[1]).len(), 2);
}

/// The `// expect: Variant name` header of an invalid fixture: the one fault `compile` must
/// report, and a name its message must contain.
fn expectation(text: &str) -> Option<(&str, &str)> {
    let line = text.lines().find_map(|l| l.strip_prefix("// expect: "))?;
    let mut words = line.split_whitespace();
    Some((words.next()?, words.next()?))
}

#[test]
fn each_invalid_model_reports_its_one_fault() {
    let mut checked = 0;
    let mut entries: Vec<_> = std::fs::read_dir(fixtures().join("invalid"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
        if stem == "syntax_error" {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let (variant, named) =
            expectation(&text).unwrap_or_else(|| panic!("{stem}: no `// expect:` header"));
        match load(&path) {
            Err(LoadError::Invalid { source, .. }) => {
                assert_eq!(source.faults.len(), 1, "{stem}: {source}");
                // A variant's Debug form starts with its name.
                let debug = format!("{:?}", source.faults[0]);
                assert!(
                    debug.starts_with(&format!("{variant} ")) || debug == variant,
                    "{stem}: expected {variant}, got {debug}"
                );
                assert!(
                    source.to_string().contains(named),
                    "{stem}: message does not name `{named}`: {source}"
                );
            }
            other => panic!("{stem}: expected an invalid-model error, got {other:?}"),
        }
        checked += 1;
    }
    assert!(checked >= 12, "only {checked} invalid fixtures");
}

#[test]
fn syntax_errors_carry_line_and_column() {
    let path = fixtures().join("invalid/syntax_error.ron");
    let text = std::fs::read_to_string(&path).unwrap();
    let line: usize = text
        .lines()
        .find_map(|l| l.strip_prefix("// expect: parse error at line "))
        .unwrap()
        .parse()
        .unwrap();
    match load(&path) {
        Err(LoadError::Parse { source, .. }) => {
            assert_eq!(source.line, line, "{source}");
            // The missing comma is after `axis: (0.0, 0.0, 1.0)`, well into the line.
            assert!(source.column > 40, "{source}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn compile_reports_every_fault_not_only_the_first() {
    let text = std::fs::read_to_string(fixtures().join("test/one_hinge.ron")).unwrap();
    let mut spec = manus_anatomy::parse(&text).unwrap();
    spec.muscles[0].ia = 0.0;
    spec.muscles[0].f_max = -1.0;
    spec.joints[0].axis = [0.0; 3];
    spec.sites[0].body = "nowhere".into();
    let err = compile(&spec).unwrap_err();
    assert_eq!(err.faults.len(), 4, "{err}");
}

/// Coupled joints, angle functions and conditional sites that cannot work are named faults:
/// a coupled joint on a body that has a DoF, driven by a coupled joint or by nothing, with
/// knots out of order; a DoF whose angle line is not finite; a conditional site that is the
/// insertion or switches on a coupled joint; and a good model with both compiles.
#[test]
fn bad_couplings_and_conditional_sites_are_named_faults() {
    use manus_anatomy::{CoupledJointSpec, CouplingFunction, PathElement};
    let base = manus_anatomy::parse(
        &std::fs::read_to_string(fixtures().join("test/two_link_finger.ron")).unwrap(),
    )
    .unwrap();
    let coupled = |name: &str, body: &str, driver: &str, x: Vec<f64>| CoupledJointSpec {
        name: name.into(),
        body: body.into(),
        axis: [0.0, 0.0, 1.0],
        pos: [0.0; 3],
        reference: None,
        driver: driver.into(),
        function: CouplingFunction::Spline {
            y: vec![0.0; x.len()],
            x,
        },
    };
    let conditional = |site: &str, joint: &str| PathElement::Conditional {
        site: site.into(),
        joint: joint.into(),
        range: [0.0, 1.0],
    };

    // A good one: the middle phalanx turned by a line of the MCP instead of its own DoF, and a
    // conditional via point.
    let mut good = base.clone();
    good.joints.retain(|j| j.name != "pip_flexion");
    good.coupled_joints.push(CoupledJointSpec {
        function: CouplingFunction::Linear {
            slope: 0.7,
            offset: 0.0,
        },
        ..coupled("pip_coupled", "middle", "mcp_flexion", vec![])
    });
    good.muscles[0]
        .path
        .insert(2, conditional("flexor_a1_pulley", "mcp_flexion"));
    let model = compile(&good).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((model.n_dof(), model.n_coupled()), (1, 1));

    let mut bad = base.clone();
    bad.joints[0].function = Some(CouplingFunction::Linear {
        slope: f64::NAN,
        offset: 0.0,
    });
    bad.coupled_joints = vec![
        coupled("on_a_dof_body", "middle", "mcp_flexion", vec![0.0, 1.0]),
        coupled(
            "by_a_coupled",
            "metacarpal",
            "on_a_dof_body",
            vec![0.0, 1.0],
        ),
        coupled("by_nothing", "metacarpal", "nowhere", vec![1.0, 0.0]),
    ];
    bad.muscles[0]
        .path
        .push(conditional("flexor_insertion", "mcp_flexion"));
    bad.muscles[1]
        .path
        .insert(2, conditional("extensor_hood", "by_nothing"));
    let err = compile(&bad).unwrap_err().to_string();
    for says in [
        "joint `mcp_flexion`: the angle function NaN q + 0 is not finite",
        "joint `on_a_dof_body`: body `middle` also has a DoF joint",
        "joint `by_a_coupled`: its driver `on_a_dof_body` is itself a coupled joint",
        "joint `by_nothing`: its driver `nowhere` is not a joint of the model",
        "joint `by_nothing`: the angle function's spline: knot abscissae must increase strictly",
        "muscle `flexor`: the conditional site `flexor_insertion` is the first or last element",
        "muscle `extensor`: the conditional site `extensor_hood` depends on `by_nothing`, which is not a DoF joint",
    ] {
        assert!(err.contains(says), "missing `{says}` in:\n{err}");
    }
}

#[test]
fn opensim_path_wraps_and_moving_sites_are_checked_and_a_good_one_compiles() {
    use manus_anatomy::{PathElement, PathWrapSpec, Quadrant, Shape, SlipSpec, SurfaceSpec};
    let base = manus_anatomy::parse(
        &std::fs::read_to_string(fixtures().join("test/two_link_finger.ron")).unwrap(),
    )
    .unwrap();
    let surface = |name: &str, shape| SurfaceSpec {
        name: name.into(),
        body: "proximal".into(),
        pos: [0.0; 3],
        quat: [1.0, 0.0, 0.0, 0.0],
        shape,
    };
    let wrap = |surface: &str, range| PathWrapSpec::new(surface, Quadrant::PlusY, range);
    let mut good = base.clone();
    good.surfaces = vec![
        surface(
            "knuckle",
            Shape::Ellipsoid {
                radii: [0.01, 0.008, 0.012],
            },
        ),
        surface("roll", Shape::Sphere { radius: 0.005 }),
    ];
    good.muscles[0].path_wraps = vec![wrap("knuckle", None), wrap("roll", Some([2, 4]))];
    // The flexor's pulley slides 1 cm per rad of the MCP along the metacarpal.
    good.sites[2].moves = Some(manus_anatomy::SiteMotion {
        joint: "mcp_flexion".into(),
        x: manus_anatomy::CouplingFunction::Linear {
            slope: 0.01,
            offset: 0.0225,
        },
        y: manus_anatomy::CouplingFunction::Linear {
            slope: 0.0,
            offset: 0.008,
        },
        z: manus_anatomy::CouplingFunction::Spline {
            x: vec![-0.35, 0.5, 1.57],
            y: vec![0.0, 0.001, 0.0],
        },
    });
    let model = compile(&good).unwrap_or_else(|e| panic!("{e}"));
    assert!(model.site_motion()[2].is_some() && model.site_motion()[1].is_none());
    let k = model.branch_ids().next().unwrap();
    assert_eq!(model.branch_wraps(k).len(), 2);
    assert_eq!(
        model.branch_wraps(k)[1].range,
        [1, 3],
        "1-based inclusive -> 0-based nodes"
    );

    let mut bad = good.clone();
    bad.muscles[0].path_wraps = vec![wrap("knuckle", Some([3, 5])), wrap("nowhere", None)];
    bad.muscles[1].path_wraps = vec![wrap("roll", None)];
    bad.muscles[1].path.insert(
        2,
        PathElement::Wrap {
            surface: "knuckle".into(),
            side: None,
        },
    );
    bad.muscles[1].slips = vec![SlipSpec {
        name: "only".into(),
        share: 1.0,
        path: vec![PathElement::Site("extensor_insertion".into())],
    }];
    // A site moving with a joint the model does not have, by a spline with knots out of order.
    bad.sites[1].moves = Some(manus_anatomy::SiteMotion {
        joint: "wrist".into(),
        x: manus_anatomy::CouplingFunction::Linear {
            slope: 0.01,
            offset: 0.0,
        },
        y: manus_anatomy::CouplingFunction::Spline {
            x: vec![1.0, 0.0],
            y: vec![0.0, 0.0],
        },
        z: manus_anatomy::CouplingFunction::Linear {
            slope: f64::INFINITY,
            offset: 0.0,
        },
    });
    let err = compile(&bad).unwrap_err().to_string();
    for says in [
        "site `flexor_a1_pulley`: moves with `wrist`, which is not a DoF joint of the model",
        "site `flexor_a1_pulley`: its y function's spline: knot abscissae must increase strictly",
        "site `flexor_a1_pulley`: its z function inf q + 0 is not finite",
        "muscle `flexor`: the wrap over `knuckle` has range [3, 5]; it needs 1 <= first <= last <= 4",
        "muscle `flexor` wraps over `nowhere`",
        "muscle `extensor`: the wrap over `roll` is an OpenSim path wrap on a muscle with slips",
        "muscle `extensor`: the wrap over `roll` is an OpenSim path wrap on a path with MuJoCo `Wrap` elements",
        "muscle `extensor`: the wrap over `knuckle` is a MuJoCo wrap over an ellipsoid",
    ] {
        assert!(err.contains(says), "missing `{says}` in:\n{err}");
    }
}
