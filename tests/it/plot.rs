//! Figures: each SVG parses, renders to a non-empty PNG, and its path data matches the plan.

use crate::common::{example, spawn_app};
use reqwest::StatusCode;
use serde_json::json;
use wheelopt::api::solve::SolveRequest;
use wheelopt::api::sweep::SweepRequest;
use wheelopt::api::sweep::validate_sweep;
use wheelopt::config::Config;
use wheelopt::plot;
use wheelopt::search::{self, Strategy};
use wheelopt::sweep::Continuation;

/// Renders `svg` at its size; returns (pixels that are not white, total pixels). With
/// WHEELOPT_PLOT_DIR set, also writes `<dir>/<name>.png` to look at.
fn render(svg: &str, name: &str) -> (usize, usize) {
    let tree =
        resvg::usvg::Tree::from_str(svg, &resvg::usvg::Options::default()).expect("the SVG parses");
    let size = tree.size().to_int_size();
    assert_eq!(size.width(), plot::WIDTH, "{name} is 800 px wide");
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height()).unwrap();
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::identity(),
        &mut pixmap.as_mut(),
    );
    if let Some(dir) = std::env::var_os("WHEELOPT_PLOT_DIR") {
        pixmap
            .save_png(std::path::Path::new(&dir).join(format!("{name}.png")))
            .unwrap();
    }
    let inked = pixmap
        .pixels()
        .iter()
        .filter(|p| (p.red(), p.green(), p.blue()) != (255, 255, 255))
        .count();
    (inked, pixmap.pixels().len())
}

/// The text of every `<text>` element.
fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|el| {
            let body = el.split_once('>')?.1;
            Some(body.split("</text>").next()?.trim().to_string())
        })
        .collect()
}

/// The points of every polyline drawn in `stroke` (e.g. "#1F77B4").
fn polylines(svg: &str, stroke: &str) -> Vec<Vec<(f64, f64)>> {
    svg.split("<polyline")
        .skip(1)
        .filter(|el| el.contains(&format!("stroke=\"{stroke}\"")))
        .filter_map(|el| {
            let pts = el.split("points=\"").nth(1)?.split('"').next()?;
            Some(
                pts.split_whitespace()
                    .filter_map(|p| {
                        let (x, y) = p.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect(),
            )
        })
        .collect()
}

#[test]
fn plan_figure_renders_and_its_path_runs_from_start_to_goal() {
    for file in [
        "example1-time-energy.json",
        "example2-case3.json",
        "example3-base.json",
    ] {
        let req: SolveRequest = serde_json::from_value(example(file)).unwrap();
        let job = req.to_job(std::time::Duration::from_secs(60)).unwrap();
        let plan = search::solve(&job.problem, &job.settings, &Strategy::starts(1)).unwrap();
        let fig = plot::plan_figure(&job.problem, &plan, &[]).unwrap();
        let (inked, total) = render(&fig.svg, file);
        assert!(
            inked > total / 100,
            "{file}: only {inked} of {total} pixels drawn"
        );
        // The path is the thick polyline in the path colour with one point per sample.
        let frame = fig.top_view.unwrap();
        let path = polylines(&fig.svg, "#1F77B4")
            .into_iter()
            .max_by_key(|p| p.len())
            .unwrap();
        assert!(path.len() >= 2);
        let spec = job.problem.spec();
        // One pixel in data units.
        let ((x0, _), (p0, _)) = frame.lower_left;
        let ((x1, _), (p1, _)) = frame.upper_right;
        let px = (x1 - x0).abs() / (p1 - p0).abs() as f64;
        for ((sx, sy), (gx, gy), what) in [
            (
                path[0],
                (spec.start.x, spec.start.y),
                "first point at the start",
            ),
            (
                *path.last().unwrap(),
                (spec.goal.x, spec.goal.y),
                "last point at the goal",
            ),
        ] {
            let (x, y) = frame.to_data(sx, sy);
            assert!(
                (x - gx).abs() <= 1.5 * px && (y - gy).abs() <= 1.5 * px,
                "{file}: {what}: drawn at ({x}, {y}), expected ({gx}, {gy})"
            );
        }
        // Axes with units, the legend names the weights, start and goal are marked.
        let t = texts(&fig.svg);
        for text in ["x (m)", "y (m)", "t (s)", "torque (N m)", "T_s (s)"] {
            assert!(
                t.iter().any(|s| s == text),
                "{file}: no {text:?} in the figure"
            );
        }
        for prefix in ["start (", "goal ("] {
            assert!(
                t.iter().any(|s| s.starts_with(prefix)),
                "{file}: no {prefix:?} label"
            );
        }
        let weights = format!("α = {}, β = {}", spec.energy_weight, spec.time_weight);
        assert!(
            t.iter().any(|s| s.contains(&weights)),
            "{file}: weights not named"
        );
    }
}

#[test]
fn sweep_figure_renders_the_trade_off_curves_and_surfaces() {
    let req: SweepRequest = serde_json::from_value(example("example3-sweep.json")).unwrap();
    let (tasks, settings, starts) = validate_sweep(&req, &Config::default()).unwrap();
    let plans = wheelopt::sweep::collect(&tasks, &settings, starts, Continuation::Rounds);
    let fig = wheelopt::api::plot::sweep_svg(&tasks, &plans).unwrap();
    let (inked, total) = render(&fig.svg, "example3-sweep");
    assert!(inked > total / 50, "only {inked} of {total} pixels drawn");
    // One curve per α in Fig. 8 and per β in Fig. 9, each named in a legend.
    let t = texts(&fig.svg);
    for w in [0, 5, 10, 15, 20] {
        assert!(t.contains(&format!("α = {w}")), "no legend for α = {w}");
        assert!(t.contains(&format!("β = {w}")), "no legend for β = {w}");
    }
    // 5 × 5 heatmap cells per surface, normalised to [0, 1], the maximum 1.
    let normalised: Vec<f64> = t
        .iter()
        .filter(|s| s.len() == 4 && s.as_bytes()[1] == b'.')
        .filter_map(|s| s.parse().ok())
        .collect();
    assert!(normalised.len() >= 50, "{} heatmap cells", normalised.len());
    assert!(normalised.iter().all(|v| (0.0..=1.0).contains(v)));
    assert!(normalised.iter().filter(|&&v| v == 1.0).count() >= 2);
    // Each surface labels its rows and columns with the weights: 17.5 is no tick of a curve's
    // axis, so the grid's own value 15 (and 20) must appear on both axes of both surfaces.
    let mut sparse = req.clone();
    sparse.energy_weights = vec![0.0, 17.5];
    sparse.time_weights = vec![2.5, 20.0];
    let (few, settings, starts) = validate_sweep(&sparse, &Config::default()).unwrap();
    let solved = wheelopt::sweep::collect(&few, &settings, starts, Continuation::Rounds);
    let t = texts(&wheelopt::api::plot::sweep_svg(&few, &solved).unwrap().svg);
    for w in ["17.5", "2.5"] {
        let n = t.iter().filter(|s| s.as_str() == w).count();
        assert!(n >= 2, "{w} labels {n} heatmap ticks in {t:?}");
    }
    // Fig. 8: the α = 0 line is the fastest at every β > 0 (pure time).
    for a in [5.0, 10.0, 15.0, 20.0] {
        for b in [5.0, 10.0, 15.0, 20.0] {
            let p = |a: f64, b: f64| {
                tasks
                    .iter()
                    .position(|t| t.energy_weight == a && t.time_weight == b)
                    .and_then(|i| plans[i].as_ref())
                    .unwrap()
                    .t_f
            };
            assert!(p(0.0, b) <= p(a, b) + 1e-6);
        }
    }
}

#[test]
fn cli_plots_requests_and_saved_responses() {
    let dir = std::env::temp_dir().join(format!("wheelopt-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bin = env!("CARGO_BIN_EXE_wheelopt");
    let examples = concat!(env!("CARGO_MANIFEST_DIR"), "/examples");
    // A saved sweep response.
    let out = std::process::Command::new(bin)
        .args(["sweep", &format!("{examples}/example3-sweep.json")])
        .output()
        .unwrap();
    assert!(out.status.success());
    let saved = dir.join("sweep.json");
    std::fs::write(&saved, &out.stdout).unwrap();
    // A request with a plan.
    let solved = std::process::Command::new(bin)
        .args(["solve", &format!("{examples}/example1-time.json")])
        .output()
        .unwrap();
    let with_plan = dir.join("with-plan.json");
    std::fs::write(
        &with_plan,
        serde_json::to_vec(&json!({
            "request": example("example1-time.json"),
            "plan": serde_json::from_slice::<serde_json::Value>(&solved.stdout).unwrap(),
        }))
        .unwrap(),
    )
    .unwrap();
    for input in [
        format!("{examples}/example1-energy.json"),
        saved.display().to_string(),
        with_plan.display().to_string(),
    ] {
        let svg = dir.join("out.svg");
        let status = std::process::Command::new(bin)
            .args(["plot", &input, "-o", &svg.display().to_string()])
            .status()
            .unwrap();
        assert!(status.success(), "plot {input}");
        let text = std::fs::read_to_string(&svg).unwrap();
        let (inked, _) = render(&text, "cli");
        assert!(inked > 0, "{input}");
    }
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"request": {"start": {"x": 0, "y": 0, "heading": 0}, "goal": {"x": 1, "y": 0, "heading": 0}}, "plan": {"u": [], "ts": []}}"#).unwrap();
    let out = std::process::Command::new(bin)
        .args(["plot", &bad.display().to_string()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("plan.u"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test]
async fn plot_endpoints_answer_svg_and_validate_like_the_json_ones() {
    let app = spawn_app(Config::default()).await;
    let resp = app
        .client
        .post(app.url("/solve/plot"))
        .json(&example("example1-time-energy.json"))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::OK);
    assert_eq!(resp.headers()["content-type"], "image/svg+xml");
    let svg = resp.text().await.unwrap();
    assert!(render(&svg, "http-solve").0 > 0);

    let plan: serde_json::Value = app
        .client
        .post(app.url("/solve"))
        .json(&example("example1-time-energy.json"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let resp = app
        .client
        .post(app.url("/solve/plot"))
        .json(&json!({ "request": example("example1-time-energy.json"), "plan": plan }))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::OK);

    let resp = app
        .client
        .post(app.url("/sweep/plot"))
        .json(&example("example3-sweep.json"))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::OK);
    assert!(render(&resp.text().await.unwrap(), "http-sweep").0 > 0);

    let mut bad = example("example1-time-energy.json");
    bad["steps"] = json!(0);
    let resp = app
        .client
        .post(app.url("/solve/plot"))
        .json(&bad)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::UNPROCESSABLE_ENTITY);
    assert!(resp.text().await.unwrap().contains("steps"));
    let resp = app
        .client
        .post(app.url("/sweep/plot"))
        .json(&json!({ "problem": example("example1-time.json"), "energy_weights": [], "time_weights": [1] }))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::UNPROCESSABLE_ENTITY);
}

/// The figures under docs/figures are what docs/figures.md's command produces from examples/.
#[test]
fn readme_figures_are_up_to_date() {
    let root = env!("CARGO_MANIFEST_DIR");
    let readme = std::fs::read_to_string(format!("{root}/docs/figures.md")).unwrap();
    assert!(
        readme.contains("wheelopt plot \"$f\" -o \"docs/figures/$(basename \"$f\" .json).svg\""),
        "docs/figures.md lost the figure command"
    );
    let names = [
        "example1-time-energy",
        "example1-energy",
        "example1-time",
        "example2-case1",
        "example2-case2",
        "example2-case3",
        "example3-sweep",
        "beyond-obstacle",
    ];
    for name in names {
        let committed = std::fs::read_to_string(format!("{root}/docs/figures/{name}.svg"))
            .unwrap_or_else(|_| panic!("docs/figures/{name}.svg is missing"));
        assert!(
            readme.contains(&format!("figures/{name}.svg")),
            "docs/figures.md does not show {name}"
        );
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_wheelopt"))
            .args(["plot", &format!("{root}/examples/{name}.json")])
            .output()
            .unwrap();
        assert!(out.status.success());
        assert!(
            String::from_utf8_lossy(&out.stdout) == committed,
            "docs/figures/{name}.svg is stale: regenerate it with the command of docs/figures.md"
        );
    }
}
