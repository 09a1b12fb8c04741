//! The figure of a sweep: the trade-off curves (Figs. 8, 9) and the heatmaps (Fig. 10).
use super::{Figure, PALETTE, PlotError, WIDTH, err, legend, padded};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One point of a sweep, for plotting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepDatum {
    /// α.
    pub energy_weight: f64,
    /// β.
    pub time_weight: f64,
    /// t_f (s).
    pub t_f: f64,
    /// E_optimal (J).
    pub e_optimal: f64,
}

/// The trade-off figure of one scenario's sweep: Figs. 8-10.
pub fn sweep_figure(points: &[SweepDatum], title: &str) -> Result<Figure, PlotError> {
    let mut alphas: Vec<f64> = points.iter().map(|p| p.energy_weight).collect();
    let mut betas: Vec<f64> = points.iter().map(|p| p.time_weight).collect();
    for v in [&mut alphas, &mut betas] {
        v.sort_by(f64::total_cmp);
        v.dedup();
    }
    let at = |a: f64, b: f64| {
        points
            .iter()
            .find(|p| p.energy_weight == a && p.time_weight == b)
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, 1100)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(err)?;
        let (upper, lower) = root.split_vertically(560);
        let (fig8, fig9) = upper.split_vertically(280);
        let (fig10t, fig10e) = lower.split_horizontally(WIDTH / 2);
        curves(
            &fig8,
            "t_f against the time weight β (one line per α)",
            "time weight β",
            "t_f (s)",
            &betas,
            &alphas,
            "α",
            |beta, alpha| at(alpha, beta).map(|p| p.t_f),
        )?;
        curves(
            &fig9,
            "E_optimal against the energy weight α (one line per β)",
            "energy weight α",
            "E_optimal (J)",
            &alphas,
            &betas,
            "β",
            |alpha, beta| at(alpha, beta).map(|p| p.e_optimal),
        )?;
        heatmap(
            &fig10t,
            "normalised time t_f / max t_f",
            &alphas,
            &betas,
            |a, b| at(a, b).map(|p| p.t_f),
        )?;
        heatmap(
            &fig10e,
            "normalised energy E / max E",
            &alphas,
            &betas,
            |a, b| at(a, b).map(|p| p.e_optimal),
        )?;
        root.present().map_err(err)?;
    }
    Ok(Figure {
        svg,
        top_view: None,
    })
}

/// Lines of `value(x, line)` over `xs`, one per entry of `lines`.
#[allow(clippy::too_many_arguments)]
fn curves(
    area: &DrawingArea<SVGBackend, Shift>,
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    xs: &[f64],
    lines: &[f64],
    line_name: &str,
    value: impl Fn(f64, f64) -> Option<f64>,
) -> Result<(), PlotError> {
    let (x0, x1) = padded(xs.iter().copied(), 0.5);
    let mut ys = Vec::new();
    for &l in lines {
        for &x in xs {
            ys.extend(value(x, l));
        }
    }
    let (y0, y1) = padded(ys.into_iter(), 0.5);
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
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(err)?;
    for (i, &l) in lines.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = xs
            .iter()
            .filter_map(|&x| value(x, l).filter(|v| v.is_finite()).map(|v| (x, v)))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(err)?
            .label(format!("{line_name} = {l}"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        chart
            .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))
            .map_err(err)?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight, 12)?;
    Ok(())
}

/// Cells of `value(α, β) / max value` over the grid, white (0) to dark blue (1), values printed.
fn heatmap(
    area: &DrawingArea<SVGBackend, Shift>,
    caption: &str,
    alphas: &[f64],
    betas: &[f64],
    value: impl Fn(f64, f64) -> Option<f64>,
) -> Result<(), PlotError> {
    let mut max = 0.0_f64;
    for &a in alphas {
        for &b in betas {
            if let Some(v) = value(a, b).filter(|v| v.is_finite()) {
                max = max.max(v);
            }
        }
    }
    let (na, nb) = (alphas.len().max(1), betas.len().max(1));
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 15))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..nb as f64, 0.0..na as f64)
        .map_err(err)?;
    chart
        .configure_mesh()
        .axis_desc_style(("sans-serif", 15))
        .disable_mesh()
        .x_desc("time weight β")
        .y_desc("energy weight α")
        .x_labels(0)
        .y_labels(0)
        .draw()
        .map_err(err)?;
    for (i, &a) in alphas.iter().enumerate() {
        for (j, &b) in betas.iter().enumerate() {
            let Some(v) = value(a, b).filter(|v| v.is_finite()) else {
                continue;
            };
            let f = if max > 0.0 {
                (v / max).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let shade = RGBColor(
                (255.0 - f * 225.0) as u8,
                (255.0 - f * 170.0) as u8,
                (255.0 - f * 80.0) as u8,
            );
            let (x, y) = (j as f64, i as f64);
            chart
                .draw_series([Rectangle::new([(x, y), (x + 1.0, y + 1.0)], shade.filled())])
                .map_err(err)?;
            let ink = if f > 0.55 { WHITE } else { BLACK };
            chart
                .draw_series([Text::new(
                    format!("{f:.2}"),
                    (x + 0.3, y + 0.6),
                    ("sans-serif", 12).into_font().color(&ink),
                )])
                .map_err(err)?;
        }
    }
    // The weights at the cells' centres, beside the axes.
    let tick = ("sans-serif", 13).into_font().color(&BLACK);
    let below = tick.pos(Pos::new(HPos::Center, VPos::Top));
    let left = tick.pos(Pos::new(HPos::Right, VPos::Center));
    chart
        .draw_series(betas.iter().enumerate().map(|(j, b)| {
            EmptyElement::at((j as f64 + 0.5, 0.0))
                + Text::new(format!("{b}"), (0, 6), below.clone())
        }))
        .map_err(err)?;
    chart
        .draw_series(alphas.iter().enumerate().map(|(i, a)| {
            EmptyElement::at((0.0, i as f64 + 0.5))
                + Text::new(format!("{a}"), (-6, 0), left.clone())
        }))
        .map_err(err)?;
    Ok(())
}
