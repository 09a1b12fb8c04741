//! Golden plans: every file in examples/ and Example 3's sweep give the same plans bit for bit
//! (status, objective, iterations, u and ts) as the recorded ones in `data/golden-plans.json`.
//!
//! The plans come from the real binary, so the record survives any change inside the crate.
//! `WHEELOPT_BLESS=1 cargo test golden` rewrites the record; a change of plans must say why.
use serde_json::{Value, json};
use std::io::Write;
use std::process::{Command, Stdio};

const RECORD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/it/data/golden-plans.json"
);

pub fn wheelopt(args: &[&str], stdin: &str) -> Value {
    let mut child = Command::new(env!("CARGO_BIN_EXE_wheelopt"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the wheelopt binary starts");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes())
        .expect("request written");
    let out = child.wait_with_output().expect("wheelopt ends");
    assert!(
        out.status.success(),
        "wheelopt {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON output")
}

/// The parts of a SolveResponse that a change of the solver would move.
fn essentials(r: &Value) -> Value {
    json!({
        "status": r["status"],
        "objective": r["objective"],
        "iterations": r["solver"]["iterations"],
        "total_iterations": r["solver"]["starts"]["total_iterations"],
        "u": r["u"],
        "ts": r["ts"],
    })
}

fn current_plans() -> Value {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples");
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("examples/")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".json"))
        .collect();
    names.sort();
    let mut out = serde_json::Map::new();
    for name in names {
        let text = std::fs::read_to_string(format!("{dir}/{name}")).expect("example");
        let mut req: Value = serde_json::from_str(&text).expect("example JSON");
        let plans = if req.get("energy_weights").is_some() {
            req["include_solutions"] = true.into();
            let resp = wheelopt(&["sweep", "-"], &req.to_string());
            let points = resp["points"].as_array().expect("points");
            Value::Array(
                points
                    .iter()
                    .map(|p| {
                        let mut e = essentials(&p["solution"]);
                        e["energy_weight"] = p["energy_weight"].clone();
                        e["time_weight"] = p["time_weight"].clone();
                        e
                    })
                    .collect(),
            )
        } else if req.get("robots").is_some() {
            let resp = wheelopt(&["fleet", "-"], &req.to_string());
            Value::Array(
                resp["plans"]
                    .as_array()
                    .expect("plans")
                    .iter()
                    .map(essentials)
                    .collect(),
            )
        } else {
            essentials(&wheelopt(&["solve", "-"], &req.to_string()))
        };
        out.insert(name, plans);
    }
    Value::Object(out)
}

#[test]
fn plans_are_bit_for_bit_the_recorded_ones() {
    let now = current_plans();
    if std::env::var_os("WHEELOPT_BLESS").is_some() {
        let text = serde_json::to_string_pretty(&now).expect("JSON");
        std::fs::write(RECORD, text + "\n").expect("record written");
        return;
    }
    let recorded: Value =
        serde_json::from_str(&std::fs::read_to_string(RECORD).expect("record")).expect("JSON");
    let (now, recorded) = (now.as_object().unwrap(), recorded.as_object().unwrap());
    assert_eq!(
        now.keys().collect::<Vec<_>>(),
        recorded.keys().collect::<Vec<_>>(),
        "examples/ changed: bless the record anew"
    );
    for (name, plan) in now {
        // serde_json's float_roundtrip makes equal JSON numbers equal f64s, bit for bit.
        assert!(
            plan == &recorded[name],
            "{name}: the plan differs from the record"
        );
    }
}
