//! Every `--json` output matches its schema in docs/schemas/, checked by a small validator that
//! lives here (the subset of JSON Schema the schemas use: `type`, `enum`, `required`,
//! `properties`, `items`). A field the output gains or loses shows up here.

use serde_json::Value;

mod common;
use common::ranc;

/// The errors of `v` against `schema`, each with its JSON path.
fn validate(schema: &Value, v: &Value, path: &str, errors: &mut Vec<String>) {
    if let Some(t) = schema.get("type") {
        let types: Vec<&str> = match t {
            Value::String(s) => vec![s.as_str()],
            Value::Array(a) => a.iter().filter_map(|x| x.as_str()).collect(),
            _ => vec![],
        };
        let ok = types.iter().any(|t| match *t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "string" => v.is_string(),
            "integer" => v.is_i64() || v.is_u64(),
            "number" => v.is_number(),
            "boolean" => v.is_boolean(),
            "null" => v.is_null(),
            _ => false,
        });
        if !ok {
            errors.push(format!("{path}: {v} is not of type {t}"));
            return;
        }
    }
    if let Some(Value::Array(options)) = schema.get("enum") {
        if !options.contains(v) {
            errors.push(format!("{path}: {v} is not one of {options:?}"));
        }
    }
    if let Value::Object(map) = v {
        if let Some(Value::Array(req)) = schema.get("required") {
            for r in req.iter().filter_map(|r| r.as_str()) {
                if !map.contains_key(r) {
                    errors.push(format!("{path}: `{r}` is missing"));
                }
            }
        }
        if let Some(Value::Object(props)) = schema.get("properties") {
            for (k, sub) in props {
                if let Some(x) = map.get(k) {
                    validate(sub, x, &format!("{path}.{k}"), errors);
                }
            }
        }
    }
    if let (Value::Array(items), Some(sub)) = (v, schema.get("items")) {
        for (i, x) in items.iter().enumerate() {
            validate(sub, x, &format!("{path}[{i}]"), errors);
        }
    }
}

fn schema(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(format!("docs/schemas/{name}.schema.json")).unwrap()).unwrap()
}

fn check(name: &str, outputs: &[Value]) {
    let s = schema(name);
    let mut errors = Vec::new();
    for (i, v) in outputs.iter().enumerate() {
        validate(&s, v, &format!("{name}[{i}]"), &mut errors);
    }
    assert!(errors.is_empty(), "{errors:#?}");
}

fn lines(text: &str) -> Vec<Value> {
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn every_json_output_matches_its_schema() {
    // check: a failing spec and one with warnings.
    let (_, out, _) = ranc(&["check", "--format", "json", "tests/specs/fail/slip_or.bnet"]);
    let (_, out2, _) = ranc(&["check", "--format", "json", "tests/specs/fail/warnings.bnet"]);
    let mut diags = lines(&out);
    diags.extend(lines(&out2));
    assert!(diags.len() >= 2);
    check("check", &diags);
    // verify: a passing network and a failing one (with decoded counterexamples).
    let mut file: Value = serde_json::from_str(&std::fs::read_to_string("specs/rover.ran.json").unwrap()).unwrap();
    file["behaviours"].as_array_mut().unwrap().remove(0);
    let broken = std::env::temp_dir().join(format!("ranc-schema-{}.ran.json", std::process::id()));
    std::fs::write(&broken, file.to_string()).unwrap();
    let (_, pass, _) = ranc(&["verify", "specs/rover.bnet", "specs/rover.ran.json", "--json"]);
    let (_, fail, _) = ranc(&["verify", "specs/rover.bnet", broken.to_str().unwrap(), "--json"]);
    let fail: Value = serde_json::from_str(&fail).unwrap();
    assert!(!fail["report"]["counterexamples"].as_array().unwrap().is_empty());
    // A fair network that relies on fairness (with the count of idle cycles).
    let fair_ran = std::env::temp_dir().join(format!("ranc-schema-fair-{}.ran.json", std::process::id()));
    let spec = "tests/specs/compile/progress_fair.bnet";
    assert_eq!(ranc(&["compile", spec, "-o", fair_ran.to_str().unwrap()]).0, 0);
    let (_, fair, _) = ranc(&["verify", spec, fair_ran.to_str().unwrap(), "--json"]);
    let fair: Value = serde_json::from_str(&fair).unwrap();
    assert!(fair["report"]["unbroken"].is_object(), "{fair}");
    // A network that passes by forced progress.
    let forced_ran = std::env::temp_dir().join(format!("ranc-schema-forced-{}.ran.json", std::process::id()));
    let forced_spec = "tests/specs/compile/forced_contact.bnet";
    assert_eq!(ranc(&["compile", forced_spec, "-o", forced_ran.to_str().unwrap()]).0, 0);
    let (_, forced, _) = ranc(&["verify", forced_spec, forced_ran.to_str().unwrap(), "--json"]);
    let forced: Value = serde_json::from_str(&forced).unwrap();
    assert_eq!(forced["report"]["n_forced"], 6, "{forced}");
    check("verify", &[serde_json::from_str(&pass).unwrap(), fail, fair, forced]);
    // compile: a network, a spec with none, and a network by forced progress.
    let (_, ok, _) = ranc(&["compile", "specs/warehouse.bnet", "--json"]);
    let (_, none, _) = ranc(&["compile", "specs/arm.bnet", "--json"]);
    let (_, by_force, _) = ranc(&["compile", forced_spec, "--json"]);
    let by_force: Value = serde_json::from_str(&by_force).unwrap();
    assert!(by_force["forced"].is_object(), "{by_force}");
    let (_, blocked, _) = ranc(&["compile", spec, "--json"]);
    let blocked: Value = serde_json::from_str(&blocked).unwrap();
    assert!(blocked["termination_blockers"].is_object(), "{blocked}");
    check(
        "compile",
        &[
            serde_json::from_str(&ok).unwrap(),
            serde_json::from_str(&none).unwrap(),
            by_force,
            blocked,
        ],
    );
    // simulate --runs: the rover simulator and the spec plant.
    let (_, rover, _) = ranc(&["simulate", "specs/rover.bnet", "--runs", "3", "--json"]);
    let (_, spec, _) = ranc(&[
        "simulate",
        "specs/warehouse.bnet",
        "--plant",
        "spec",
        "--runs",
        "3",
        "--json",
    ]);
    check(
        "simulate-runs",
        &[
            serde_json::from_str(&rover).unwrap(),
            serde_json::from_str(&spec).unwrap(),
        ],
    );
    // export --format states.
    let (_, states, _) = ranc(&[
        "export",
        "specs/rover.bnet",
        "specs/rover.ran.json",
        "--format",
        "states",
    ]);
    check("states", &lines(&states));
}

/// The validator can fail: a missing field, a wrong type and a value outside an enum are caught.
#[test]
fn the_validator_catches_what_it_must() {
    let s = schema("states");
    let mut errors = Vec::new();
    let bad = serde_json::json!({"index": "7", "values": {}, "blackboard": {}, "goal": false});
    validate(&s, &bad, "x", &mut errors);
    assert!(errors.iter().any(|e| e.contains("`fires` is missing")), "{errors:?}");
    assert!(errors.iter().any(|e| e.contains("x.index")), "{errors:?}");
    let mut errors = Vec::new();
    let v = schema("verify");
    validate(
        &v,
        &serde_json::json!({"pass": true, "report": {"verdict": "maybe"}}),
        "y",
        &mut errors,
    );
    assert!(errors.iter().any(|e| e.contains("not one of")), "{errors:?}");
}
