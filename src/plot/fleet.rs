//! A fleet's figure: every robot's path in one top view, its start and goal, and where each
//! robot is at common time marks, labelled with the time.
use super::{
    Chart, Figure, GREY, PALETTE, PlotError, WIDTH, circle, equal_scale, err, map_chart, padded,
};
use crate::plan::Plan;
use crate::problem::Problem;
use plotters::prelude::*;

/// Time marks per figure, about: the spacing is a round number of seconds.
const MARKS: f64 = 8.0;

/// The spacing of about [`MARKS`] marks over `span` seconds: 1, 2 or 5 times a power of ten.
fn mark_spacing(span: f64) -> f64 {
    let raw = (span / MARKS).max(1e-3);
    let base = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|f| f * base)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * base)
}

/// The figure of a fleet: `problems[i]` and `plans[i]` (`None` for a robot without a plan) of
/// the robot called `ids[i]`; the fixed obstacles are the first problem's.
pub fn fleet_figure(
    problems: &[Problem],
    plans: &[Option<Plan>],
    ids: &[String],
    separation: f64,
) -> Result<Figure, PlotError> {
    let motions: Vec<Option<Vec<[f64; 3]>>> = problems
        .iter()
        .zip(plans)
        .map(|(p, plan)| plan.as_ref().map(|plan| crate::fleet::motion(p, plan)))
        .collect();
    let reach = separation / 2.0;
    let xs = problems
        .iter()
        .flat_map(|p| [p.spec().start.x, p.spec().goal.x])
        .chain(motions.iter().flatten().flatten().map(|m| m[1]))
        .flat_map(|v| [v - reach, v + reach]);
    let ys = problems
        .iter()
        .flat_map(|p| [p.spec().start.y, p.spec().goal.y])
        .chain(motions.iter().flatten().flatten().map(|m| m[2]))
        .flat_map(|v| [v - reach, v + reach]);
    let (x, y) = equal_scale(padded(xs, 1.0), padded(ys, 1.0), (690.0, 690.0));
    let (t0, t1) = motions
        .iter()
        .flatten()
        .fold((f64::INFINITY, 0.0f64), |(a, b), m| {
            (
                a.min(m.first().map_or(a, |s| s[0])),
                b.max(m.last().map_or(b, |s| s[0])),
            )
        });
    let spacing = mark_spacing(t1 - t0.min(t1));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let caption = format!(
            "Fleet of {}: paths, and positions every {spacing} s; separation {separation} m",
            ids.len()
        );
        let mut chart = map_chart(&root, caption, x, y)?;
        if let Some(first) = problems.first() {
            chart
                .draw_series(
                    first
                        .spec()
                        .obstacles
                        .iter()
                        .map(|o| Polygon::new(circle(o.x, o.y, o.radius), GREY.mix(0.5).filled())),
                )
                .map_err(err)?;
        }
        for (i, (problem, motion)) in problems.iter().zip(&motions).enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            draw_robot(
                &mut chart,
                problem,
                motion.as_deref(),
                &ids[i],
                color,
                spacing,
            )?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(Figure {
        svg,
        top_view: None,
    })
}

/// One robot: its path, its start (dot) and goal (ring), and its position at every multiple of
/// `spacing` seconds, labelled with the time.
fn draw_robot(
    chart: &mut Chart,
    problem: &Problem,
    motion: Option<&[[f64; 3]]>,
    id: &str,
    color: RGBColor,
    spacing: f64,
) -> Result<(), PlotError> {
    let spec = problem.spec();
    let (s, g) = (spec.start, spec.goal);
    chart
        .draw_series([Circle::new((s.x, s.y), 5, color.filled())])
        .map_err(err)?;
    chart
        .draw_series([Circle::new((g.x, g.y), 7, color.stroke_width(2))])
        .map_err(err)?;
    let Some(motion) = motion else {
        return Ok(());
    };
    chart
        .draw_series(LineSeries::new(
            motion.iter().map(|m| (m[1], m[2])),
            color.stroke_width(2),
        ))
        .map_err(err)?
        .label(id.to_string())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    let mut next = (motion.first().map_or(0.0, |m| m[0]) / spacing).ceil() * spacing;
    for m in motion {
        if m[0] + 1e-9 < next {
            continue;
        }
        chart
            .draw_series([Circle::new((m[1], m[2]), 3, color.filled())])
            .map_err(err)?;
        chart
            .draw_series([Text::new(
                format!("{next}"),
                (m[1], m[2]),
                ("sans-serif", 10).into_font().color(&color),
            )])
            .map_err(err)?;
        next += spacing;
    }
    Ok(())
}
