//! `manus model render`: the skeleton and every muscle path of a model at a posture, drawn from
//! two orthographic views, muscles coloured by group.

use plotters::prelude::*;

use crate::anatomy::Model;
use crate::kinematics::{kinematics_at, KinematicsData};
use crate::output::plot::PlotError;

/// A muscle's colour group, from its name (`view::muscle_group`).
fn group(name: &str) -> (&'static str, RGBColor) {
    let g = crate::output::view::muscle_group(name);
    let colour = match g {
        "forearm flexors" => RGBColor(213, 94, 0),
        "forearm extensors" => RGBColor(0, 114, 178),
        "elbow and forearm rotators" => RGBColor(0, 158, 115),
        "thenar" => RGBColor(204, 121, 167),
        "hypothenar" => RGBColor(230, 159, 0),
        "interossei" => RGBColor(86, 180, 233),
        "lumbricals" => RGBColor(240, 228, 66),
        _ => RGBColor(120, 120, 120),
    };
    (g, colour)
}

/// SVG of `model` at posture `q` [rad]: a palmar and a lateral view side by side.
pub fn render_svg(model: &Model, q: &[f64]) -> Result<String, PlotError> {
    let err = |e: String| PlotError {
        what: "the model",
        message: e,
    };
    let mut data = KinematicsData::new(model);
    kinematics_at(model, &mut data, q).map_err(|e| err(e.to_string()))?;

    // View axes: for a hand model (bodies lunate, proxph2, proxph5), the forearm-hand long axis
    // and the line across the MCP joints, so the first view looks at the palm; otherwise the
    // bodies' longest extent and their widest spread across it.
    let pts: Vec<nalgebra::Vector3<f64>> = data.body_xpos().to_vec();
    let at = |name: &str| model.body_id(name).map(|b| pts[b.index()]);
    let moving: Vec<nalgebra::Vector3<f64>> = pts.iter().skip(1).copied().collect();
    let origin = moving.first().copied().unwrap_or_default();
    let (long, across) = match (at("lunate"), at("proxph2"), at("proxph5")) {
        (Some(w), Some(m2), Some(m5)) => {
            let long = (0.5 * (m2 + m5) - w)
                .try_normalize(1e-12)
                .unwrap_or(nalgebra::Vector3::y());
            let d = m2 - m5;
            (long, d - long * d.dot(&long))
        }
        _ => {
            let far = moving
                .iter()
                .copied()
                .max_by(|a, b| (a - origin).norm().total_cmp(&(b - origin).norm()))
                .unwrap_or_default();
            let long = (far - origin)
                .try_normalize(1e-12)
                .unwrap_or(nalgebra::Vector3::y());
            let mut across = nalgebra::Vector3::zeros();
            for a in &moving {
                for b in &moving {
                    let d = (a - b) - long * (a - b).dot(&long);
                    if d.norm() > across.norm() {
                        across = d;
                    }
                }
            }
            (long, across)
        }
    };
    let across = across
        .try_normalize(1e-12)
        .unwrap_or_else(|| long.cross(&nalgebra::Vector3::x()).normalize());
    let normal = long.cross(&across);
    let views = [("palmar view", across), ("lateral view", normal)];

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1400, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(format!("{e:?}")))?;
        let (title, body) = root.split_vertically(50);
        title
            .draw(&Text::new(
                format!(
                    "{}: skeleton and muscle paths ({} muscles); dots are joints, lines bones (root not drawn)",
                    model.name(),
                    model.n_muscles()
                ),
                (20, 15),
                ("sans-serif", 24),
            ))
            .map_err(|e| err(format!("{e:?}")))?;
        let (left, right) = body.split_horizontally(700);
        for (area, (label, horizontal)) in [left, right].iter().zip(views) {
            let project = |p: &nalgebra::Vector3<f64>| {
                ((p - origin).dot(&horizontal), (p - origin).dot(&long))
            };
            // Frame the moving bodies (the fixed root can be far up the arm).
            let all: Vec<(f64, f64)> = moving.iter().map(project).collect();
            let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for &(x, y) in &all {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
            // Equal scales on both axes, with a margin.
            let half = 0.55 * (x1 - x0).max(y1 - y0).max(1e-3);
            let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            let mut chart = ChartBuilder::on(area)
                .caption(label, ("sans-serif", 18))
                .margin(10)
                .build_cartesian_2d((cx - half)..(cx + half), (cy + half)..(cy - half))
                .map_err(|e| err(format!("{e:?}")))?;
            // Muscles first, bones on top.
            for k in model.branch_ids() {
                let m = model.branch_muscle()[k.index()].index();
                let (_, colour) = group(&model.muscle_name()[m]);
                let line: Vec<(f64, f64)> = data.branch_points(k).iter().map(project).collect();
                chart
                    .draw_series(LineSeries::new(line, colour.mix(0.8).stroke_width(2)))
                    .map_err(|e| err(format!("{e:?}")))?;
            }
            // Bones, from each moving body to its parent; the fixed root's own bone (the
            // humerus in hand38) is left out, as it would run off the frame.
            for b in model.body_ids() {
                if let Some(p) = model.body_parent()[b.index()].filter(|p| p.index() != 0) {
                    let seg = vec![
                        project(&data.body_xpos()[p.index()]),
                        project(&data.body_xpos()[b.index()]),
                    ];
                    chart
                        .draw_series(LineSeries::new(seg, BLACK.stroke_width(4)))
                        .map_err(|e| err(format!("{e:?}")))?;
                }
            }
            chart
                .draw_series(model.joint_ids().map(|j| {
                    Circle::new(project(&data.joint_xanchor()[j.index()]), 4, BLACK.filled())
                }))
                .map_err(|e| err(format!("{e:?}")))?;
            // Muscle names at their insertions (last path point), small.
            for m in model.muscle_ids() {
                let k = model
                    .muscle_branches(m)
                    .last()
                    .expect("a muscle has a branch");
                if let Some(p) = data.branch_points(k).last() {
                    let (_, colour) = group(&model.muscle_name()[m.index()]);
                    chart
                        .draw_series(std::iter::once(Text::new(
                            model.muscle_name()[m.index()].clone(),
                            project(p),
                            ("sans-serif", 11).into_font().color(&colour),
                        )))
                        .map_err(|e| err(format!("{e:?}")))?;
                }
            }
        }
        // Legend of groups.
        let groups = [
            "forearm flexors",
            "forearm extensors",
            "elbow and forearm rotators",
            "thenar",
            "hypothenar",
            "interossei",
        ];
        for (i, g) in groups.iter().enumerate() {
            let (_, c) = ["FDS", "EDC", "BRD", "APB", "ADM", "DI"].map(group)[i];
            let y = 20 + 18 * i as i32;
            body.draw(&Rectangle::new([(1180, y), (1200, y + 10)], c.filled()))
                .map_err(|e| err(format!("{e:?}")))?;
            body.draw(&Text::new(g.to_string(), (1205, y - 2), ("sans-serif", 13)))
                .map_err(|e| err(format!("{e:?}")))?;
        }
        root.present().map_err(|e| err(format!("{e:?}")))?;
    }
    Ok(svg)
}
