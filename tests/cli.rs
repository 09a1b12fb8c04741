//! The command line: examples solve, bad input fails cleanly naming the field.
use std::io::Write;
use std::process::{Command, Stdio};

fn run(args: &[&str], stdin: &str) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_wheelopt"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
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
        } else {
            "solve"
        };
        let (code, out, err) = run(&[cmd, path.to_str().unwrap()], "");
        assert_eq!(code, 0, "{name}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        if cmd == "solve" {
            assert_eq!(v["status"], "optimal", "{name}");
        } else {
            assert_eq!(v["summary"]["points"], 25, "{name}");
        }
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
