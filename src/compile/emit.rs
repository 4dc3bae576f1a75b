//! Output of a compiled network: a text table and Graphviz.

use crate::model::Model;
use crate::ran::Ran;

/// The network as a table, highest priority first, with the derived
/// suppressions.
pub fn table(model: &Model, ran: &Ran) -> String {
    let sup = ran.suppression_graph(model);
    let mut rows = vec![vec![
        "#".to_string(),
        "behaviour".to_string(),
        "stimulus".to_string(),
        "suppresses".to_string(),
    ]];
    for (i, b) in ran.behaviours.iter().enumerate() {
        let s: Vec<String> = sup.suppressed_by(i).iter().map(|l| (l + 1).to_string()).collect();
        rows.push(vec![
            (i + 1).to_string(),
            b.name.clone(),
            model.formula_text(&b.stimulus),
            if s.is_empty() { "-".to_string() } else { s.join(",") },
        ]);
    }
    crate::text::table(&rows)
}

fn esc(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// Graphviz: behaviours as nodes (priority number, name, stimulus), and every suppression edge of
/// docs/semantics.md from the higher to the lower behaviour (it pre-empts it in some state), drawn
/// like the paper's Fig. 5 with the goal achievers (lowest priority) at the bottom. Suppression is
/// not transitive (4 may suppress 5 and 5 suppress 7 while 4 never meets 7), so no edge is left out:
/// a path in the picture never stands for an edge that does not exist.
pub fn dot(model: &Model, ran: &Ran) -> String {
    let mut out = String::new();
    out.push_str(&format!("digraph \"{}\" {{\n", esc(&model.name)));
    out.push_str("  rankdir=TB;\n  node [shape=box, fontname=\"Helvetica\", fontsize=11];\n");
    out.push_str("  edge [color=\"#c0392b\", style=dashed, arrowhead=tee, fontsize=9];\n");
    for (i, b) in ran.behaviours.iter().enumerate() {
        let stim = model.formula_text(&b.stimulus);
        out.push_str(&format!(
            "  b{i} [label=\"{}. {}\\nwhen {}\"];\n",
            i + 1,
            esc(&b.name),
            esc(&stim)
        ));
    }
    // Priority order top to bottom, even where no suppression links two
    // neighbours.
    for i in 1..ran.behaviours.len() {
        out.push_str(&format!("  b{} -> b{i} [style=invis];\n", i - 1));
    }
    for (h, l) in ran.suppression_graph(model).edges() {
        out.push_str(&format!("  b{h} -> b{l};\n"));
    }
    out.push_str("}\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{check_text, CheckOptions};

    /// The picture draws exactly the suppression relation: every edge is one, and none is left out
    /// (a chain of edges must never suggest a suppression that does not exist).
    #[test]
    fn the_picture_draws_every_suppression_and_nothing_else() {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/rover.bnet")).unwrap();
        let model = check_text("rover.bnet", &text, &CheckOptions::default()).model.unwrap();
        let json = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/rover.ran.json")).unwrap();
        let ran = crate::ran::load(&model, &crate::Source::new("rover.ran.json", json)).unwrap();
        let sup = ran.suppression_graph(&model);
        let picture = dot(&model, &ran);
        let drawn: Vec<(usize, usize)> = picture
            .lines()
            .filter(|l| l.contains("->") && !l.contains("invis"))
            .map(|l| {
                let t: Vec<usize> = l
                    .split(|c: char| !c.is_ascii_digit())
                    .filter(|w| !w.is_empty())
                    .map(|w| w.parse().unwrap())
                    .collect();
                (t[0], t[1])
            })
            .collect();
        assert_eq!(drawn.len(), sup.edges().count(), "{picture}");
        for (h, l) in drawn {
            assert!(sup.suppresses(h, l), "b{h} -> b{l} is drawn but does not exist");
        }
    }
}
