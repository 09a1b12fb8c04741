//! The paper's figures as SVG (plotters' SVG backend): for a plan, the top view of the path with
//! the heading, the robot's footprint and the start and goal poses (Figs. 3, 6), the wheel torques
//! over time (Fig. 4) and the sampling periods per step (Fig. 5), with the terminal errors
//! (Fig. 7) in the caption; for a sweep, t_f against the time weight per energy weight (Fig. 8),
//! E_optimal against the energy weight per time weight (Fig. 9) and the normalised time and energy
//! over the weight grid as heatmaps (Fig. 10); for a fleet, every robot's path in one top view
//! with time marks.
//!
//! Figures are 800 px wide on a white background. Nothing here knows HTTP.

mod fleet;
mod sweep;

use crate::plan::Plan;
use crate::problem::Problem;
use crate::reference::ReferenceSample;
pub use fleet::fleet_figure;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
pub use sweep::{SweepDatum, sweep_figure};

/// Width of every figure (px).
pub const WIDTH: u32 = 800;

/// A plotting failure (a drawing backend error; not expected with the SVG backend).
#[derive(Debug, thiserror::Error)]
#[error("cannot draw the figure: {0}")]
pub struct PlotError(String);

fn err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError(format!("{e:?}"))
}

/// Where the top view's data coordinates land in the SVG: the pixel positions of two data
/// points, enough to invert the (linear, equal-scale) mapping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopViewFrame {
    /// Data (x, y) of the lower-left corner of the plotting area and its pixel position.
    pub lower_left: ((f64, f64), (i32, i32)),
    /// Data (x, y) of the upper-right corner and its pixel position.
    pub upper_right: ((f64, f64), (i32, i32)),
}

impl TopViewFrame {
    /// Data coordinates of pixel `(px, py)`.
    pub fn to_data(&self, px: f64, py: f64) -> (f64, f64) {
        let ((x0, y0), (p0, q0)) = self.lower_left;
        let ((x1, y1), (p1, q1)) = self.upper_right;
        (
            x0 + (px - p0 as f64) / (p1 - p0) as f64 * (x1 - x0),
            y0 + (py - q0 as f64) / (q1 - q0) as f64 * (y1 - y0),
        )
    }
}

/// A drawn figure.
#[derive(Debug, Clone)]
pub struct Figure {
    /// The SVG document.
    pub svg: String,
    /// The top view's coordinate frame (plan figures only).
    pub top_view: Option<TopViewFrame>,
}

const PATH: RGBColor = RGBColor(31, 119, 180);
const RIGHT: RGBColor = RGBColor(214, 39, 40);
const LEFT: RGBColor = RGBColor(44, 160, 44);
const GREY: RGBColor = RGBColor(120, 120, 120);
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn finite_or(v: f64, d: f64) -> f64 {
    if v.is_finite() { v } else { d }
}

/// Range of `values` padded by 8% (and at least ±`min_half` around the middle).
fn padded(values: impl Iterator<Item = f64>, min_half: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let mid = 0.5 * (lo + hi);
    let half = (0.5 * (hi - lo) * 1.08).max(min_half);
    (mid - half, mid + half)
}

/// Draws the legend box of `chart`'s labelled series.
fn legend<'a, 'b: 'a>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    position: SeriesLabelPosition,
    font_size: u32,
) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", font_size))
        .draw()
        .map_err(err)
}

/// Time kept per step for drawing a plan's figure when a solve and its figure share one time
/// limit: the figure of N = 2000 takes about 4 ms in a release build, and 15 ms unoptimised.
pub const FIGURE_TIME_PER_STEP: std::time::Duration = std::time::Duration::from_micros(8);

/// The figure of a plan of `problem`: top view (with the `reference` samples, if any), torques,
/// sampling periods.
pub fn plan_figure(
    problem: &Problem,
    plan: &Plan,
    reference: &[ReferenceSample],
) -> Result<Figure, PlotError> {
    let spec = problem.spec();
    let height = 1180;
    let mut svg = String::new();
    let frame;
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (top, rest) = root.split_vertically(640);
        let (torque_area, ts_area) = rest.split_vertically(280);
        frame = top_view(&top, problem, plan, reference)?;
        torques(&torque_area, spec, plan)?;
        periods(&ts_area, spec, plan)?;
        root.present().map_err(err)?;
    }
    Ok(Figure {
        svg,
        top_view: Some(frame),
    })
}

/// The chart type of every panel: f64 axes on an SVG backend.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn top_view(
    area: &DrawingArea<SVGBackend, Shift>,
    problem: &Problem,
    plan: &Plan,
    reference: &[ReferenceSample],
) -> Result<TopViewFrame, PlotError> {
    let spec = problem.spec();
    let ((x0, x1), (y0, y1)) = top_view_extent(problem, plan);
    let e = plan.terminal_error;
    let caption = format!(
        "Top view: α = {}, β = {}; t_f = {:.3} s, E = {:.3} J, z = {:.3}; final errors \
         Δp = ({:.1e}, {:.1e}) m, Δφ = {:.1e} rad",
        spec.energy_weight,
        spec.time_weight,
        plan.t_f,
        plan.e_optimal,
        plan.objective,
        e.x,
        e.y,
        e.heading
    );
    let mut chart = map_chart(area, caption, (x0, x1), (y0, y1))?;
    draw_obstacles(&mut chart, problem)?;
    draw_moving(&mut chart, problem, plan)?;
    draw_path(&mut chart, problem, plan)?;
    draw_reference(&mut chart, reference)?;
    draw_poses(&mut chart, problem)?;
    legend(&mut chart, SeriesLabelPosition::UpperRight, 13)?;
    Ok(TopViewFrame {
        lower_left: ((x0, y0), chart.backend_coord(&(x0, y0))),
        upper_right: ((x1, y1), chart.backend_coord(&(x1, y1))),
    })
}

/// The top view's x and y ranges: the path, start, goal and obstacles with a margin, at equal
/// scale on both axes.
fn top_view_extent(problem: &Problem, plan: &Plan) -> ((f64, f64), (f64, f64)) {
    let spec = problem.spec();
    let b = problem.robot().b();
    let xs = plan.trajectory.iter().map(|s| s.state[0]);
    let ys = plan.trajectory.iter().map(|s| s.state[1]);
    let reach = b * 1.5;
    // Obstacles count by their inflated extent.
    let ox = spec.obstacles.iter().flat_map(|o| {
        let r = problem.inflated_radius(o);
        [o.x - r, o.x + r]
    });
    let oy = spec.obstacles.iter().flat_map(|o| {
        let r = problem.inflated_radius(o);
        [o.y - r, o.y + r]
    });
    let (x0, x1) = padded(
        xs.chain([spec.start.x, spec.goal.x])
            .flat_map(|v| [v - reach, v + reach])
            .chain(ox),
        1.0,
    );
    let (y0, y1) = padded(
        ys.chain([spec.start.y, spec.goal.y])
            .flat_map(|v| [v - reach, v + reach])
            .chain(oy),
        1.0,
    );
    // The plotting area is about 690 × 540 px.
    equal_scale((x0, x1), (y0, y1), (690.0, 540.0))
}

/// The ranges `x` and `y` widened about their middles to the same scale on a plotting area of
/// `area` px.
fn equal_scale(x: (f64, f64), y: (f64, f64), area: (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let (pw, ph) = area;
    let scale = ((x.1 - x.0) / pw).max((y.1 - y.0) / ph);
    let (cx, cy) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
    (
        (cx - 0.5 * scale * pw, cx + 0.5 * scale * pw),
        (cy - 0.5 * scale * ph, cy + 0.5 * scale * ph),
    )
}

/// A top view's chart on `area`: x and y in metres over `x` and `y`, with `caption`.
fn map_chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    caption: String,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Result<Chart<'a, 'b>, PlotError> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 15))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .axis_desc_style(("sans-serif", 15))
        .label_style(("sans-serif", 13))
        .x_desc("x (m)")
        .y_desc("y (m)")
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// Obstacles (filled) and their radius plus clearance (outline).
fn draw_obstacles(chart: &mut Chart, problem: &Problem) -> Result<(), PlotError> {
    let spec = problem.spec();
    if !spec.obstacles.is_empty() {
        chart
            .draw_series(
                spec.obstacles
                    .iter()
                    .map(|o| Polygon::new(circle(o.x, o.y, o.radius), GREY.mix(0.5).filled())),
            )
            .map_err(err)?
            .label("obstacle")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, GREY.mix(0.5).filled()));
        if spec.clearance > 0.0 {
            chart
                .draw_series(
                    spec.obstacles.iter().map(|o| {
                        PathElement::new(circle(o.x, o.y, problem.inflated_radius(o)), GREY)
                    }),
                )
                .map_err(err)?
                .label(format!("obstacle + clearance {} m", spec.clearance))
                .legend(|(x, y)| Circle::new((x + 10, y), 5, GREY));
        }
    }
    Ok(())
}

/// A circle of radius `r` about (x, y), as a closed polyline.
fn circle(x: f64, y: f64, r: f64) -> Vec<(f64, f64)> {
    (0..=64)
        .map(|i| {
            let a = i as f64 / 64.0 * std::f64::consts::TAU;
            (x + r * a.cos(), y + r * a.sin())
        })
        .collect()
}

/// The samples at which the top view draws the robot's footprint (and the moving obstacles).
fn marks(plan: &Plan) -> Vec<usize> {
    let n = plan.trajectory.len().saturating_sub(1).max(1);
    (0..=5)
        .map(|i| (i * n / 5).min(plan.trajectory.len().saturating_sub(1)))
        .collect()
}

/// Moving obstacles: each path dashed, and the obstacle where it is at the footprints' times.
fn draw_moving(chart: &mut Chart, problem: &Problem, plan: &Plan) -> Result<(), PlotError> {
    let spec = problem.spec();
    if spec.moving_obstacles.is_empty() || plan.trajectory.is_empty() {
        return Ok(());
    }
    for o in &spec.moving_obstacles {
        let pts: Vec<(f64, f64)> = o.path.iter().map(|w| (w.x, w.y)).collect();
        chart
            .draw_series(DashedLineSeries::new(pts, 5, 4, GREY.into()))
            .map_err(err)?;
    }
    let at_marks = marks(plan).into_iter().flat_map(|i| {
        let t = plan.trajectory[i].t;
        spec.moving_obstacles.iter().map(move |o| {
            let (c, _) = o.at(t);
            Polygon::new(circle(c[0], c[1], o.radius), GREY.mix(0.3).filled())
        })
    });
    chart
        .draw_series(at_marks)
        .map_err(err)?
        .label("moving obstacle at the footprints' times")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, GREY.mix(0.3).filled()));
    Ok(())
}

/// The path, the heading along it, and the robot's footprint at a few samples.
fn draw_path(chart: &mut Chart, problem: &Problem, plan: &Plan) -> Result<(), PlotError> {
    let spec = problem.spec();
    let b = problem.robot().b();
    let label = format!(
        "path (α = {}, β = {})",
        spec.energy_weight, spec.time_weight
    );
    chart
        .draw_series(LineSeries::new(
            plan.trajectory.iter().map(|s| (s.state[0], s.state[1])),
            PATH.stroke_width(2),
        ))
        .map_err(err)?
        .label(label)
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], PATH.stroke_width(2)));
    // Heading along the path.
    let tick = 0.6 * b;
    chart
        .draw_series(plan.trajectory.iter().map(|s| {
            let (x, y, p) = (s.state[0], s.state[1], s.state[2]);
            PathElement::new(
                vec![(x, y), (x + tick * p.cos(), y + tick * p.sin())],
                PATH.mix(0.6),
            )
        }))
        .map_err(err)?
        .label("heading φ")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 12, y - 6)], PATH.mix(0.6)));
    // Footprint at a few samples: the axle (2b wide) and a body outline.
    chart
        .draw_series(marks(plan).iter().map(|&i| {
            let s = &plan.trajectory[i].state;
            footprint(s[0], s[1], s[2], b)
        }))
        .map_err(err)?
        .label("robot footprint")
        .legend(|(x, y)| {
            PathElement::new(
                vec![
                    (x, y - 5),
                    (x + 16, y - 5),
                    (x + 16, y + 5),
                    (x, y + 5),
                    (x, y - 5),
                ],
                GREY,
            )
        });
    Ok(())
}

/// The start and goal poses, each with its heading.
/// The reference samples as dots, named with their period in the legend.
fn draw_reference(chart: &mut Chart, reference: &[ReferenceSample]) -> Result<(), PlotError> {
    let [first, second, ..] = reference else {
        return Ok(());
    };
    let label = format!("reference every {} s", second.t - first.t);
    let dot = RGBColor(255, 127, 14);
    chart
        .draw_series(
            reference
                .iter()
                .map(|s| Circle::new((s.state[0], s.state[1]), 2, dot.filled())),
        )
        .map_err(err)?
        .label(label)
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, dot.filled()));
    Ok(())
}

fn draw_poses(chart: &mut Chart, problem: &Problem) -> Result<(), PlotError> {
    let spec = problem.spec();
    let b = problem.robot().b();
    for (pose, name, color) in [(spec.start, "start", LEFT), (spec.goal, "goal", RIGHT)] {
        let (x, y, p) = (pose.x, pose.y, pose.heading);
        chart
            .draw_series([Circle::new((x, y), 6, color.filled())])
            .map_err(err)?
            .label(format!("{name} ({x:.2}, {y:.2}, {p:.2} rad)"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, color.filled()));
        chart
            .draw_series([PathElement::new(
                vec![(x, y), (x + 2.0 * b * p.cos(), y + 2.0 * b * p.sin())],
                color.stroke_width(3),
            )])
            .map_err(err)?;
    }
    Ok(())
}

/// Outline of the robot at (x, y, φ): a box 2b wide across the axle, b long behind to 0.6 b
/// ahead of it.
fn footprint(x: f64, y: f64, phi: f64, b: f64) -> PathElement<(f64, f64)> {
    let (c, s) = (phi.cos(), phi.sin());
    let corners = [
        (-0.5 * b, -b),
        (0.8 * b, -b),
        (0.8 * b, b),
        (-0.5 * b, b),
        (-0.5 * b, -b),
    ];
    PathElement::new(
        corners
            .iter()
            .map(|&(f, l)| (x + f * c - l * s, y + f * s + l * c))
            .collect::<Vec<_>>(),
        GREY,
    )
}

fn torques(
    area: &DrawingArea<SVGBackend, Shift>,
    spec: &crate::problem::ProblemSpec,
    plan: &Plan,
) -> Result<(), PlotError> {
    let t_end = finite_or(plan.t_f, 1.0).max(1e-9);
    let lo = spec.torque.min.min(
        plan.torque
            .iter()
            .map(|t| t[0].min(t[1]))
            .fold(0.0, f64::min),
    );
    let hi = spec.torque.max.max(
        plan.torque
            .iter()
            .map(|t| t[0].max(t[1]))
            .fold(0.0, f64::max),
    );
    let pad = 0.1 * (hi - lo).max(1e-9);
    let mut chart = ChartBuilder::on(area)
        .caption(
            "Wheel torques τ_R, τ_L (held over each step)",
            ("sans-serif", 15),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .axis_desc_style(("sans-serif", 15))
        .label_style(("sans-serif", 13))
        .x_desc("t (s)")
        .y_desc("torque (N m)")
        .draw()
        .map_err(err)?;
    let t0 = plan.trajectory.first().map_or(0.0, |s| s.t);
    let times: Vec<f64> = plan.trajectory.iter().map(|s| s.t - t0).collect();
    for (i, (name, color)) in [("τ_R (right)", RIGHT), ("τ_L (left)", LEFT)]
        .into_iter()
        .enumerate()
    {
        let mut pts = Vec::with_capacity(2 * plan.torque.len());
        for (k, t) in plan.torque.iter().enumerate() {
            pts.push((times[k], t[i]));
            pts.push((times[k + 1], t[i]));
        }
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    for limit in [spec.torque.min, spec.torque.max] {
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, limit), (t_end, limit)],
                6,
                4,
                GREY.into(),
            ))
            .map_err(err)?;
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight, 13)?;
    Ok(())
}

fn periods(
    area: &DrawingArea<SVGBackend, Shift>,
    spec: &crate::problem::ProblemSpec,
    plan: &Plan,
) -> Result<(), PlotError> {
    let n = plan.ts.len().max(1);
    let top = spec
        .sampling_period
        .max
        .max(plan.ts.iter().copied().fold(0.0, f64::max))
        * 1.1;
    let mut chart = ChartBuilder::on(area)
        .caption("Sampling periods T_s(k)", ("sans-serif", 15))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..n as f64, 0.0..finite_or(top, 1.0).max(1e-9))
        .map_err(err)?;
    chart
        .configure_mesh()
        .axis_desc_style(("sans-serif", 15))
        .label_style(("sans-serif", 13))
        .x_desc("step k")
        .y_desc("T_s (s)")
        .draw()
        .map_err(err)?;
    chart
        .draw_series(plan.ts.iter().enumerate().map(|(k, &t)| {
            Rectangle::new(
                [(k as f64 + 0.1, 0.0), (k as f64 + 0.9, t)],
                PATH.mix(0.7).filled(),
            )
        }))
        .map_err(err)?
        .label("T_s")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], PATH.mix(0.7).filled()));
    for limit in [spec.sampling_period.min, spec.sampling_period.max] {
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, limit), (n as f64, limit)],
                6,
                4,
                GREY.into(),
            ))
            .map_err(err)?;
    }
    Ok(())
}
