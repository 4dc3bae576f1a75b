//! BehaviorTree.CPP v4 XML (`ranc export --format btcpp`): the network as a reactive fallback
//! over its behaviours in priority order, after a goal check. Each behaviour is a reactive
//! sequence of its stimulus, "not yet its `until`", and its action; the tree is ticked again and
//! again, so a higher behaviour whose stimulus comes true pre-empts (halts) the running one, as in
//! the network. Sensor tests are BehaviorTree.CPP's own `ScriptCondition` nodes over one
//! blackboard entry per sensor, an integer ([`super::value_number`]); the actions are nodes the
//! user registers, one per spec action, listed in the `TreeNodesModel` for Groot2's palette.

use super::{runs, value_number, xml_escape};
use crate::model::{Formula, Model};
use crate::ran::Ran;

/// A formula as a BehaviorTree.CPP script expression over the blackboard entries.
pub fn script(model: &Model, f: &Formula) -> String {
    match f {
        Formula::Const(true) => "true".to_string(),
        Formula::Const(false) => "false".to_string(),
        Formula::In(s, set) => {
            let sensor = &model.sensors[s.idx()];
            let size = sensor.domain.size() as u32;
            let name = &sensor.name;
            // A negative literal in parentheses: BehaviorTree.CPP's script grammar refuses a
            // unary minus after other operators (`a && b == -1`).
            let num = |v: u32| match value_number(&sensor.domain, v) {
                n if n < 0 => format!("({n})"),
                n => n.to_string(),
            };
            let parts: Vec<String> = runs(set.iter())
                .into_iter()
                .map(|(a, b)| match (a == 0, b + 1 == size) {
                    (true, true) => "true".to_string(),
                    _ if a == b => format!("{name} == {}", num(a)),
                    (true, false) => format!("{name} <= {}", num(b)),
                    (false, true) => format!("{name} >= {}", num(a)),
                    (false, false) => format!("({name} >= {} && {name} <= {})", num(a), num(b)),
                })
                .collect();
            match parts.len() {
                0 => "false".to_string(),
                1 => parts.into_iter().next().unwrap_or_default(),
                _ => format!("({})", parts.join(" || ")),
            }
        }
        Formula::Not(g) => format!("!({})", script(model, g)),
        Formula::And(fs) => join(model, fs, " && ", "true"),
        Formula::Or(fs) => join(model, fs, " || ", "false"),
        Formula::Implies(a, b) => format!("(!({}) || {})", script(model, a), script(model, b)),
    }
}

fn join(model: &Model, fs: &[Formula], op: &str, empty: &str) -> String {
    match fs {
        [] => empty.to_string(),
        [f] => script(model, f),
        _ => format!("({})", fs.iter().map(|f| script(model, f)).collect::<Vec<_>>().join(op)),
    }
}

/// The network as BehaviorTree.CPP v4 XML; the main tree's ID is the spec's name.
pub fn xml(model: &Model, ran: &Ran) -> String {
    let tree_id = xml_escape(&model.name);
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    out.push_str(&format!(
        "<!-- The network for spec `{}`, exported by ranc for BehaviorTree.CPP v4 (docs/interop.md).\n",
        xml_escape(&model.name).replace("--", "- -")
    ));
    out.push_str(
        "     Blackboard: one integer entry per sensor (bool 0/1; real: -1, 0, 1 for -, 0, +; integers as they are):\n",
    );
    for s in &model.sensors {
        let values: Vec<String> = (0..s.domain.size() as u32)
            .map(|v| format!("{}={}", s.domain.label(v), value_number(&s.domain, v)))
            .collect();
        out.push_str(&format!(
            "       {}: {}\n",
            xml_escape(&s.name),
            xml_escape(&values.join(" "))
        ));
    }
    out.push_str("     Register one stateful action node per action; it runs until halted. -->\n");
    out.push_str(&format!(
        "<root BTCPP_format=\"4\" main_tree_to_execute=\"{tree_id}\">\n"
    ));
    out.push_str(&format!("  <BehaviorTree ID=\"{tree_id}\">\n"));
    out.push_str(&format!(
        "    <ReactiveFallback name=\"{} network\">\n",
        xml_escape(&model.name)
    ));
    out.push_str(&format!(
        "      <ScriptCondition name=\"goal: {}\" code=\"{}\"/>\n",
        xml_escape(&model.formula_text(&model.goal)),
        xml_escape(&script(model, &model.goal))
    ));
    for (i, b) in ran.behaviours.iter().enumerate() {
        out.push_str(&format!(
            "      <ReactiveSequence name=\"{}. {}\">\n",
            i + 1,
            xml_escape(&b.name)
        ));
        if b.stimulus != Formula::Const(true) {
            out.push_str(&format!(
                "        <ScriptCondition name=\"when {}\" code=\"{}\"/>\n",
                xml_escape(&model.formula_text(&b.stimulus)),
                xml_escape(&script(model, &b.stimulus))
            ));
        }
        if b.until != Formula::Const(false) {
            out.push_str(&format!(
                "        <ScriptCondition name=\"until {}\" code=\"{}\"/>\n",
                xml_escape(&model.formula_text(&b.until)),
                xml_escape(&format!("!({})", script(model, &b.until)))
            ));
        }
        let action = &model.action(b.action).name;
        out.push_str(&format!(
            "        <{} name=\"{}\"/>\n",
            xml_escape(action),
            xml_escape(action)
        ));
        out.push_str("      </ReactiveSequence>\n");
    }
    out.push_str("    </ReactiveFallback>\n");
    out.push_str("  </BehaviorTree>\n");
    out.push_str("  <TreeNodesModel>\n");
    for a in &model.actions {
        out.push_str(&format!("    <Action ID=\"{}\"/>\n", xml_escape(&a.name)));
    }
    out.push_str("  </TreeNodesModel>\n");
    out.push_str("</root>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{check_text, CheckOptions};

    const SPEC: &str = "spec t
sensor d: real >= 0
sensor h: real
sensor k: 0..8
sensor b: bool
goal d = 0
action go { when h = 0 & k = 0 then d = 0 }
action turn { when h != 0 then h = 0 }
action back { when k != 0 then k = 0 }
";

    fn model() -> Model {
        check_text("t.bnet", SPEC, &CheckOptions::default())
            .model
            .expect("the spec checks")
    }

    #[test]
    fn sensor_tests_become_blackboard_scripts() {
        let m = model();
        let f = |text: &str| crate::spec::formula_for(&m, text, &mut Vec::new()).expect("a formula");
        assert_eq!(script(&m, &f("h = 0")), "h == 0");
        assert_eq!(script(&m, &f("h != 0")), "(h == (-1) || h == 1)");
        assert_eq!(script(&m, &f("h < 0")), "h == (-1)");
        assert_eq!(script(&m, &f("k in 1..4")), "(k >= 1 && k <= 4)");
        assert_eq!(script(&m, &f("k >= 5")), "k >= 5");
        assert_eq!(script(&m, &f("d = 0 & !b")), "(d == 0 && !(b == 1))");
    }

    #[test]
    fn the_tree_has_the_goal_first_then_the_behaviours_in_priority_order() {
        let m = model();
        let ran = crate::compile::compile(&m, &Default::default()).expect("compiles").ran;
        let x = xml(&m, &ran);
        assert!(
            x.contains("<root BTCPP_format=\"4\" main_tree_to_execute=\"t\">"),
            "{x}"
        );
        let goal = x.find("name=\"goal: d = 0\"").expect("a goal check");
        let first = x.find("<ReactiveSequence name=\"1. ").expect("behaviour 1");
        assert!(goal < first);
        for a in ["go", "turn", "back"] {
            assert!(x.contains(&format!("<Action ID=\"{a}\"/>")), "{a} in the palette");
        }
    }
}
