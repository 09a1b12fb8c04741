//! The OpenAPI document teaches: every operation's request examples are the files of examples/
//! and answer as shipped on the real server, and every field says what it is.
use crate::common::spawn_app;
use serde_json::Value;
use wheelopt::config::Config;

fn document() -> Value {
    serde_json::from_str(&wheelopt::api::openapi::document()).unwrap()
}

#[tokio::test]
async fn every_request_example_is_an_example_file_and_answers_as_shipped() {
    let doc = document();
    let app = spawn_app(Config::default()).await;
    let mut files = std::collections::BTreeSet::new();
    for path in [
        "/solve",
        "/solve/plot",
        "/sweep",
        "/sweep/plot",
        "/fleet",
        "/fleet/plot",
    ] {
        let examples =
            doc["paths"][path]["post"]["requestBody"]["content"]["application/json"]["examples"]
                .as_object()
                .unwrap_or_else(|| panic!("{path} has no request examples"));
        assert!(!examples.is_empty());
        for (name, example) in examples {
            // Taken from examples/, unchanged.
            let file = example["description"].as_str().unwrap();
            let shipped: Value = serde_json::from_str(
                &std::fs::read_to_string(format!("{}/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap(),
            )
            .unwrap();
            assert_eq!(example["value"], shipped, "{path} {name}");
            assert!(example["summary"].is_string());
            files.insert(file.to_string());
            let resp = app
                .client
                .post(app.url(path))
                .json(&example["value"])
                .send()
                .await
                .unwrap();
            assert_eq!(resp.status(), 200, "{path} {name}");
            if path.ends_with("/plot") {
                assert!(
                    resp.text().await.unwrap().starts_with("<svg"),
                    "{path} {name}"
                );
                continue;
            }
            let body: Value = resp.json().await.unwrap();
            if path == "/solve" || path == "/fleet" {
                assert_eq!(body["status"], "optimal", "{name}: {}", body["message"]);
            } else {
                assert_eq!(body["summary"]["complete"], true, "{name}");
                assert_eq!(body["summary"]["statuses"]["numerical_error"], 0, "{name}");
            }
        }
    }
    // Every request file of examples/ is some operation's example.
    let shipped = std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/examples"))
        .unwrap()
        .filter_map(|e| {
            let name = e.ok()?.file_name().into_string().ok()?;
            name.ends_with(".json").then(|| format!("examples/{name}"))
        })
        .collect::<std::collections::BTreeSet<_>>();
    assert_eq!(files, shipped);
}

/// The description of a property: its own, or that of the schema its `oneOf` refers to.
fn described(property: &Value) -> bool {
    property.get("description").is_some_and(|d| d.is_string())
        || property["oneOf"]
            .as_array()
            .is_some_and(|alts| alts.iter().any(|a| a.get("description").is_some()))
}

#[test]
fn every_schema_and_field_is_described_and_the_conventions_are_stated() {
    let doc = document();
    let mut missing = Vec::new();
    for (name, schema) in doc["components"]["schemas"].as_object().unwrap() {
        if schema.get("description").is_none() {
            missing.push(name.clone());
        }
        for (field, property) in schema["properties"].as_object().into_iter().flatten() {
            if !described(property) {
                missing.push(format!("{name}.{field}"));
            }
        }
    }
    assert!(missing.is_empty(), "undescribed: {missing:?}");
    let info = doc["info"]["description"].as_str().unwrap();
    for convention in [
        "heading of 0 faces +x",
        "counter-clockwise",
        "SI units",
        "right wheel",
    ] {
        assert!(
            info.contains(convention),
            "the description lacks {convention:?}"
        );
    }
    let start = &doc["components"]["schemas"]["Start"]["properties"];
    assert!(
        start["heading"]["description"]
            .as_str()
            .unwrap()
            .contains("counter-clockwise")
    );
    let robot = &doc["components"]["schemas"]["Robot"]["properties"];
    assert!(
        robot["mass_offset"]["description"]
            .as_str()
            .unwrap()
            .contains("ahead")
    );
}
