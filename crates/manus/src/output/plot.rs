//! Figures as SVG (plotters).

use plotters::prelude::*;

use crate::muscle::{active_force_length, passive_force_length, MuscleConstants};
use crate::sim::force_set::ForcePlane;

/// A figure that could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {what}: {message}")]
pub struct PlotError {
    pub what: &'static str,
    pub message: String,
}

fn plot_err<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> PlotError {
    move |e| PlotError {
        what,
        message: format!("{e:?}"),
    }
}

/// The paper's Fig. 9: normalised total force F/F_max = a f(eps) + f_p(eps) against fibre
/// strain eps in [-0.5, 0.5], for a = 0, 0.25, 0.5, 0.75 and 1, with the passive part
/// (dashed) and the active parts (dotted) drawn apart from the totals (solid). `ia` is the
/// Walter constant of the curve shown (the paper does not give the one of its figure).
pub fn muscle_curves_svg(ia: f64, c: &MuscleConstants) -> Result<String, PlotError> {
    const WHAT: &str = "the muscle curves";
    let activations = [0.0, 0.25, 0.5, 0.75, 1.0];
    let n = 400;
    let strains: Vec<f64> = (0..=n)
        .map(|k| c.strain_min + (c.strain_max - c.strain_min) * k as f64 / n as f64)
        .collect();
    let total = |a: f64, e: f64| a * active_force_length(e, ia, c).0 + passive_force_length(e, c).0;
    let y_max = strains
        .iter()
        .map(|&e| total(1.0, e))
        .fold(1.0f64, f64::max)
        * 1.05;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err(WHAT))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("Normalised muscle force (paper Fig. 9; Walter ia = {ia})"),
                ("sans-serif", 22),
            )
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(c.strain_min..c.strain_max, 0.0..y_max)
            .map_err(plot_err(WHAT))?;
        chart
            .configure_mesh()
            .x_desc("fibre strain eps = (l - l0(a)) / l0(a)")
            .y_desc("F / F_max")
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err(WHAT))?;
        let colours = [
            RGBColor(120, 120, 120),
            RGBColor(44, 123, 182),
            RGBColor(0, 158, 115),
            RGBColor(230, 159, 0),
            RGBColor(213, 94, 0),
        ];
        for (&a, colour) in activations.iter().zip(colours) {
            // The active force stops at the ends of the operating range: draw each curve only
            // where it is defined so the jump is not drawn as a vertical line.
            chart
                .draw_series(LineSeries::new(
                    strains.iter().map(|&e| (e, total(a, e))),
                    colour.stroke_width(3),
                ))
                .map_err(plot_err(WHAT))?
                .label(format!("total, a = {a}"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
                });
            if a > 0.0 {
                chart
                    .draw_series(DashedLineSeries::new(
                        strains
                            .iter()
                            .map(|&e| (e, a * active_force_length(e, ia, c).0)),
                        2,
                        4,
                        colour.stroke_width(1),
                    ))
                    .map_err(plot_err(WHAT))?;
            }
        }
        chart
            .draw_series(DashedLineSeries::new(
                strains.iter().map(|&e| (e, passive_force_length(e, c).0)),
                8,
                5,
                BLACK.stroke_width(2),
            ))
            .map_err(plot_err(WHAT))?
            .label("passive f_p (eq. 7)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(plot_err(WHAT))?;
        root.draw(&Text::new(
            "thin dashed: active part a f(eps) (eq. 5)",
            (80, 575),
            ("sans-serif", 14),
        ))
        .map_err(plot_err(WHAT))?;
        root.present().map_err(plot_err(WHAT))?;
    }
    Ok(svg)
}

/// A time-series figure: one line per named series against time [s].
pub fn time_series_svg(
    title: &str,
    y_label: &str,
    time: &[f64],
    series: &[(String, Vec<f64>)],
) -> Result<String, PlotError> {
    let styled: Vec<Styled<'_>> = series
        .iter()
        .enumerate()
        .map(|(k, (name, values))| Styled {
            name,
            values,
            colour: k,
            dash: Dash::Solid,
        })
        .collect();
    styled_time_series_svg(title, y_label, time, &styled)
}

/// How a line is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dash {
    Solid,
    Dashed,
    Dotted,
}

/// One line of [`styled_time_series_svg`]: its legend name, values, colour (an index into
/// the palette) and dash.
#[derive(Debug, Clone, Copy)]
pub struct Styled<'a> {
    pub name: &'a str,
    pub values: &'a [f64],
    pub colour: usize,
    pub dash: Dash,
}

/// A line as (legend name, values, colour, dash), the form figures are assembled in.
pub type Line = (String, Vec<f64>, usize, Dash);

/// [`Styled`] views of `lines`.
pub fn styled(lines: &[Line]) -> Vec<Styled<'_>> {
    lines
        .iter()
        .map(|(name, values, colour, dash)| Styled {
            name,
            values,
            colour: *colour,
            dash: *dash,
        })
        .collect()
}

/// A time-series figure whose lines choose their colour and dash (e.g. colour per muscle,
/// dash per model in a before/after comparison).
pub fn styled_time_series_svg(
    title: &str,
    y_label: &str,
    time: &[f64],
    series: &[Styled<'_>],
) -> Result<String, PlotError> {
    styled_xy_svg(title, "time [s]", y_label, time, series)
}

/// Lines of `series` against `x` (one value per x each), labelled axes, styled lines.
pub fn styled_xy_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    time: &[f64],
    series: &[Styled<'_>],
) -> Result<String, PlotError> {
    const WHAT: &str = "the line plot";
    let (t0, t1) = (
        time.first().copied().unwrap_or(0.0),
        time.last()
            .copied()
            .unwrap_or(1.0)
            .max(time.first().copied().unwrap_or(0.0) + 1e-9),
    );
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for &x in s.values {
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 620)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err(WHAT))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(20)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .right_y_label_area_size(0)
            .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
            .map_err(plot_err(WHAT))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(plot_err(WHAT))?;
        for s in series {
            let colour = Palette99::pick(s.colour).to_rgba();
            let style = colour.stroke_width(2);
            let points = time.iter().copied().zip(s.values.iter().copied());
            let drawn = match s.dash {
                Dash::Solid => chart.draw_series(LineSeries::new(points, style)),
                Dash::Dashed => chart.draw_series(DashedLineSeries::new(points, 8, 5, style)),
                Dash::Dotted => chart.draw_series(DashedLineSeries::new(points, 2, 4, style)),
            }
            .map_err(plot_err(WHAT))?;
            let dash = s.dash;
            drawn.label(s.name.to_string()).legend(move |(x, y)| {
                // One 18-pixel dash is a solid legend line.
                let (size, gap) = match dash {
                    Dash::Solid => (18, 1),
                    Dash::Dashed => (8, 5),
                    Dash::Dotted => (2, 4),
                };
                plotters::element::DashedPathElement::new(
                    vec![(x, y), (x + 18, y)],
                    size,
                    gap,
                    style,
                )
            });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(plot_err(WHAT))?;
        root.present().map_err(plot_err(WHAT))?;
    }
    Ok(svg)
}

/// A heat map of values in [0, 1] (e.g. activations): one row per name, time along x,
/// averaged into at most `max_columns` time bins so the SVG stays small.
pub fn heat_map_svg(
    title: &str,
    time: &[f64],
    names: &[String],
    // values[frame][row]
    values: &[Vec<f64>],
    max_columns: usize,
) -> Result<String, PlotError> {
    const WHAT: &str = "the heat map";
    let n_frames = time.len().min(values.len());
    let n_rows = names.len();
    let (t0, t1) = match (time.first(), time.get(n_frames.max(1) - 1)) {
        (Some(&a), Some(&b)) if b > a => (a, b),
        (Some(&a), _) => (a, a + 1.0),
        _ => (0.0, 1.0),
    };
    let columns = n_frames.clamp(1, max_columns.max(1));
    let mut svg = String::new();
    {
        let height = (90 + 16 * n_rows as u32).max(300);
        let root = SVGBackend::with_string(&mut svg, (1000, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err(WHAT))?;
        let (map, legend) = root.split_horizontally(900);
        let mut chart = ChartBuilder::on(&map)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1, -0.5..(n_rows as f64 - 0.5))
            .map_err(plot_err(WHAT))?;
        let label = |y: &f64| {
            let k = y.round();
            if (y - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < n_rows {
                names[k as usize].clone()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("time [s]")
            .y_labels(n_rows.max(1))
            .y_label_formatter(&label)
            .y_label_style(("sans-serif", 11))
            .draw()
            .map_err(plot_err(WHAT))?;
        let width = (t1 - t0) / columns as f64;
        let mut cells = Vec::with_capacity(columns * n_rows);
        for c in 0..columns {
            let (a, b) = (
                c * n_frames / columns,
                ((c + 1) * n_frames / columns).max(c * n_frames / columns + 1),
            );
            for r in 0..n_rows {
                let mean = (a..b.min(n_frames))
                    .map(|f| values[f].get(r).copied().unwrap_or(0.0))
                    .sum::<f64>()
                    / (b.min(n_frames) - a).max(1) as f64;
                let x = t0 + c as f64 * width;
                cells.push(Rectangle::new(
                    [(x, r as f64 - 0.5), (x + width, r as f64 + 0.5)],
                    heat_colour(mean).filled(),
                ));
            }
        }
        chart.draw_series(cells).map_err(plot_err(WHAT))?;
        // Colour scale.
        let mut bar = ChartBuilder::on(&legend)
            .margin_top(60)
            .margin_bottom(55)
            .margin_right(25)
            .y_label_area_size(45)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)
            .map_err(plot_err(WHAT))?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_labels(6)
            .y_label_style(("sans-serif", 12))
            .draw()
            .map_err(plot_err(WHAT))?;
        bar.draw_series((0..50).map(|k| {
            let v = k as f64 / 50.0;
            Rectangle::new([(0.0, v), (1.0, v + 0.02)], heat_colour(v + 0.01).filled())
        }))
        .map_err(plot_err(WHAT))?;
        root.present().map_err(plot_err(WHAT))?;
    }
    Ok(svg)
}

/// A sequential colour scale, white at 0 through yellow and orange to dark red at 1, with
/// more contrast at the low end where most activations lie; values outside [0, 1] are clipped.
fn heat_colour(v: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [255.0, 255.0, 255.0]),
        (0.1, [254.0, 224.0, 144.0]),
        (0.3, [253.0, 141.0, 60.0]),
        (0.6, [215.0, 48.0, 39.0]),
        (1.0, [103.0, 0.0, 13.0]),
    ];
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let k = STOPS.iter().position(|s| v <= s.0).unwrap_or(4).max(1);
    let ((v0, a), (v1, b)) = (STOPS[k - 1], STOPS[k]);
    let t = (v - v0) / (v1 - v0);
    let c = |i: usize| (a[i] + (b[i] - a[i]) * t).round() as u8;
    RGBColor(c(0), c(1), c(2))
}

/// The feasible fingertip force sets of `manus model force-set`: one panel per plane, the
/// largest force along each direction drawn as the boundary polygon [N], with the plane's two
/// axes (positive first axis to the right, positive second axis up).
pub fn force_set_svg(title: &str, planes: &[ForcePlane]) -> Result<String, PlotError> {
    const WHAT: &str = "force set";
    let mut svg = String::new();
    {
        let width = 480 * planes.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (width, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err(WHAT))?;
        let root = root
            .titled(title, ("sans-serif", 20))
            .map_err(plot_err(WHAT))?;
        let panels = root.split_evenly((1, planes.len().max(1)));
        for (ForcePlane { name, axes, points }, area) in planes.iter().zip(panels.iter()) {
            let r = points.iter().map(|p| p.1).fold(1.0f64, f64::max) * 1.1;
            let mut chart = ChartBuilder::on(area)
                .caption(name, ("sans-serif", 16))
                .margin(15)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(-r..r, -r..r)
                .map_err(plot_err(WHAT))?;
            chart
                .configure_mesh()
                .x_desc(format!("{} force [N] (negative: opposite)", axes[0]))
                .y_desc(format!("{} force [N]", axes[1]))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(plot_err(WHAT))?;
            let mut boundary: Vec<(f64, f64)> = points
                .iter()
                .map(|&(t, f)| (f * t.cos(), f * t.sin()))
                .collect();
            if let Some(&first) = boundary.first() {
                boundary.push(first);
            }
            chart
                .draw_series(std::iter::once(Polygon::new(
                    boundary.clone(),
                    RGBColor(44, 123, 182).mix(0.25).filled(),
                )))
                .map_err(plot_err(WHAT))?;
            chart
                .draw_series(LineSeries::new(
                    boundary,
                    RGBColor(44, 123, 182).stroke_width(2),
                ))
                .map_err(plot_err(WHAT))?;
        }
        root.present().map_err(plot_err(WHAT))?;
    }
    Ok(svg)
}

/// A movement's figures: the angles of the DoF that move (more than 0.5 deg) [deg] and every
/// DoF's joint torque `tau` [frame][dof] (N m), as two SVG documents.
pub fn motion_figures(
    model: &crate::anatomy::Model,
    t: &crate::input::trajectory::Trajectory,
    tau: &[Vec<f64>],
) -> Result<(String, String), PlotError> {
    let moving: Vec<usize> = (0..model.n_dof())
        .filter(|&j| {
            let (lo, hi) =
                t.q.iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                        (a.min(q[j]), b.max(q[j]))
                    });
            hi - lo > 0.5f64.to_radians()
        })
        .collect();
    let angles: Vec<(String, Vec<f64>)> = moving
        .iter()
        .map(|&j| {
            (
                model.joint_name()[j].clone(),
                t.q.iter().map(|q| q[j].to_degrees()).collect(),
            )
        })
        .collect();
    let torques: Vec<(String, Vec<f64>)> = (0..model.n_dof())
        .map(|j| {
            (
                model.joint_name()[j].clone(),
                tau.iter().map(|r| r[j]).collect(),
            )
        })
        .collect();
    let a = time_series_svg(
        &format!("{}: joint angles (DoF that move)", t.name),
        "angle [deg]",
        &t.time,
        &angles,
    )?;
    let b = time_series_svg(
        &format!("{}: joint torques (inverse dynamics, gravity -z)", t.name),
        "torque [N m]",
        &t.time,
        &torques,
    )?;
    Ok((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fig9_has_a_curve_per_activation_and_labelled_axes() {
        let svg = muscle_curves_svg(1.0, &MuscleConstants::PAPER).unwrap();
        assert!(svg.starts_with("<svg"));
        for label in [
            "a = 0",
            "a = 0.25",
            "a = 0.5",
            "a = 0.75",
            "a = 1",
            "F / F_max",
            "fibre strain",
            "passive",
        ] {
            assert!(svg.contains(label), "no `{label}` in the figure");
        }
        // Five totals, four active parts and the passive curve.
        assert!(
            svg.matches("<polyline").count() >= 6,
            "{}",
            svg.matches("<polyline").count()
        );
    }
}
