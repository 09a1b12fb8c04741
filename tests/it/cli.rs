//! The command line: examples solve, bad input fails cleanly naming the field.
use std::io::Write;
use std::process::{Command, Stdio};

fn run(args: &[&str], stdin: &str) -> (i32, String, String) {
    run_with(args, stdin, &[])
}

fn run_with(args: &[&str], stdin: &str, env: &[(&str, &str)]) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_wheelopt"))
        .args(args)
        .env_remove("RUST_LOG")
        .envs(env.iter().copied())
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A command that exits before reading (a usage error) closes its stdin: ignore the pipe.
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    let out = child.wait_with_output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn every_example_file_solves() {
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/examples")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        let cmd = if name.contains("sweep") {
            "sweep"
        } else if name.contains("fleet") {
            "fleet"
        } else {
            "solve"
        };
        let (code, out, err) = run(&[cmd, path.to_str().unwrap()], "");
        assert_eq!(code, 0, "{name}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        if cmd == "solve" || cmd == "fleet" {
            assert_eq!(v["status"], "optimal", "{name}");
        } else {
            assert_eq!(v["summary"]["points"], 25, "{name}");
        }
    }
}

#[test]
fn rust_log_traces_the_iterations_on_stderr_and_leaves_stdout_the_answer() {
    let file = "examples/example1-time.json";
    let (code, quiet, err) = run(&["solve", file], "");
    assert_eq!(code, 0, "{err}");
    assert!(err.is_empty(), "{err}");
    let trace = [("RUST_LOG", "wheelopt=trace"), ("NO_COLOR", "1")];
    let (code, out, err) = run_with(&["solve", file], "", &trace);
    assert_eq!(code, 0, "{err}");
    // The same answer, but for the wall time.
    let plan = |text: &str| {
        let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
        v["solver"]["solve_time_ms"] = 0.into();
        v
    };
    let (plan, quiet) = (plan(&out), plan(&quiet));
    assert!(plan == quiet, "the traced solve answered differently");
    let lines = err
        .lines()
        .filter(|l| l.contains("interior-point iteration"));
    assert_eq!(
        lines.count() as u64,
        plan["solver"]["starts"]["total_iterations"]
    );
}

#[test]
fn bench_gives_the_time_per_iteration_of_one_start() {
    let (code, out, err) = run(&["bench", "--starts", "1", "--repeat", "1", "--json"], "");
    assert_eq!(code, 0, "{err}");
    let rows: Vec<serde_json::Value> = serde_json::from_str(&out).unwrap();
    assert_eq!(rows.len(), 7);
    for r in &rows {
        let (median, its) = (
            r["median_ms"].as_f64().unwrap(),
            r["iterations"].as_f64().unwrap(),
        );
        let per = r["us_per_iteration"].as_f64().unwrap();
        assert!(its > 0.0 && per > 0.0, "{r}");
        assert!(
            (per * its - median * 1e3).abs() <= 1e-9 * median * 1e3,
            "{r}"
        );
    }
}

#[test]
fn bad_input_names_the_field_and_exits_nonzero() {
    let base = r#""start": {"x": 7, "y": 1, "heading": 1.57}, "goal": {"x": -7, "y": -1, "heading": -1.57}"#;
    let cases = [
        ("{\"start\": ".to_string(), "EOF"),
        (format!("{{{base}, \"stepz\": 4}}"), "stepz"),
        (format!("{{{base}, \"steps\": 0}}"), "steps"),
        (format!("{{{base}, \"steps\": 100000}}"), "steps"),
        (format!("{{{base}, \"steps\": -3}}"), "steps"),
        (
            format!("{{{base}, \"sampling_period\": {{\"min\": 3}}}}"),
            "sampling_period.min",
        ),
        (
            format!("{{{base}, \"robot\": {{\"body_mass\": 0}}}}"),
            "robot.body_mass",
        ),
        (
            format!("{{{base}, \"tolerances\": {{\"heading\": -1}}}}"),
            "tolerances.heading",
        ),
        (
            format!("{{{base}, \"weights\": {{\"time\": 1e400}}}}"),
            "weights.time",
        ),
        (
            r#"{"goal": {"x": 0, "y": 0, "heading": 0}}"#.to_string(),
            "start",
        ),
        // Objects are objects: serde would read a struct from an array of its fields.
        (format!("{{{base}, \"torque\": []}}"), "torque"),
        (
            format!("{{{base}, \"obstacles\": [[1, 2, 0.5]]}}"),
            "obstacles[0]",
        ),
        (
            r#"[{"x": 7, "y": 1, "heading": 1.57}, {"x": -7, "y": -1, "heading": -1.57}]"#
                .to_string(),
            "expected a JSON object",
        ),
    ];
    for (input, field) in cases {
        let (code, out, err) = run(&["solve", "-"], &input);
        assert_eq!(code, 2, "{input}: {err}");
        assert!(out.is_empty());
        assert!(
            err.contains(field),
            "{input}: stderr {err:?} does not name {field}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "one message: {err}");
    }
    let (code, _, err) = run(&["solve", "no/such/file.json"], "");
    assert_eq!(code, 2);
    assert!(err.contains("no/such/file.json"));
}

#[test]
fn solve_flags_override_the_request() {
    // RK4, two obstacles and a clearance given as flags over Example 1.
    let (code, out, err) = run(
        &[
            "solve",
            "examples/example1-time-energy.json",
            "--discretization",
            "rk4",
            "--substeps",
            "4",
            "--obstacle",
            "0,0,1.5",
            "--obstacle",
            "3,2,0.5",
            "--clearance",
            "0.2",
        ],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["status"], "optimal");
    let margin = v["obstacle_margin"].as_f64().unwrap();
    assert!(margin >= -1e-6, "margin {margin}");
    assert!(v["fidelity"]["position_error"].as_f64().unwrap() < 1e-4);

    // Heading wrap and a moving start as flags.
    let (code, out, err) = run(
        &["solve", "-", "--heading-wrap", "--start-speeds", "1.0,0.8"],
        r#"{"start": {"x": 0, "y": 0, "heading": 0}, "goal": {"x": 4, "y": 1, "heading": 6.2}}"#,
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["status"], "optimal");
    let heading = v["goal_heading"].as_f64().unwrap();
    assert!(
        (heading - (6.2 - std::f64::consts::TAU)).abs() < 1e-9,
        "{heading}"
    );
    assert_eq!(v["trajectory"][0]["v_r"], 1.0);

    // A malformed flag and an invalid value fail cleanly, naming them.
    let (code, _, err) = run(
        &["solve", "examples/example1-time.json", "--obstacle", "1,2"],
        "",
    );
    assert_eq!(code, 2);
    assert!(err.contains("--obstacle"), "{err}");
    let (code, _, err) = run(
        &[
            "solve",
            "examples/example1-time.json",
            "--obstacle",
            "1,2,-1",
        ],
        "",
    );
    assert_eq!(code, 2);
    assert!(err.contains("obstacles[0].radius"), "{err}");
}

#[test]
fn the_command_lines_defaults_are_the_configs_defaults() {
    use clap::Parser;
    if std::env::vars().any(|(k, _)| k.starts_with("WHEELOPT_")) {
        return; // the environment would override the defaults under test
    }
    let parsed = wheelopt::api::cli::Cli::try_parse_from(["wheelopt"]).unwrap();
    assert_eq!(
        format!("{:?}", parsed.config),
        format!("{:?}", wheelopt::config::Config::default())
    );
}

#[test]
fn each_subcommand_shows_only_its_own_flags() {
    let help = |args: &[&str]| run(args, "").1;
    let serve = help(&["serve", "--help"]);
    for flag in [
        "--addr",
        "--max-in-flight",
        "--max-connections",
        "--shutdown-grace-s",
    ] {
        assert!(serve.contains(flag), "serve --help lacks {flag}");
    }
    let solve = help(&["solve", "--help"]);
    assert!(solve.contains("--discretization") && solve.contains("--obstacle"));
    for command in [
        &["solve", "--help"][..],
        &["sweep", "--help"],
        &["bench", "--help"],
    ] {
        let text = help(command);
        for flag in ["--max-in-flight", "--max-connections", "--log-format"] {
            assert!(
                !text.contains(flag),
                "{command:?} lists the server's {flag}"
            );
        }
    }
    // A server flag given to solve is refused, not ignored.
    let (code, _, err) = run(&["solve", "-", "--max-in-flight", "2"], "{}");
    assert_ne!(code, 0);
    assert!(err.contains("--max-in-flight"), "{err}");
    // Without a subcommand the server's flags still apply (serve is the default).
    use clap::Parser;
    let cli =
        wheelopt::api::cli::Cli::try_parse_from(["wheelopt", "--max-in-flight", "3"]).unwrap();
    assert_eq!(cli.config.max_in_flight, Some(3));
}

#[test]
fn a_request_of_the_other_kind_gets_the_right_subcommand() {
    let root = env!("CARGO_MANIFEST_DIR");
    let sweep = format!("{root}/examples/example3-sweep.json");
    let (code, _, err) = run(&["solve", &sweep], "");
    assert_eq!(code, 2);
    assert!(
        err.contains(&format!("run `wheelopt sweep {sweep}`")),
        "{err}"
    );
    let solve = format!("{root}/examples/example1-time.json");
    let (code, _, err) = run(&["sweep", &solve], "");
    assert_eq!(code, 2);
    assert!(
        err.contains(&format!("run `wheelopt solve {solve}`")),
        "{err}"
    );
}
