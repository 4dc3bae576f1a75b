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

/// Graphviz: behaviours as nodes (stimulus in the label), suppression
/// edges from the higher to the lower behaviour, drawn like the paper's
/// Fig. 5 with the goal achievers (lowest priority) at the bottom.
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
    // Suppression edges in transitive reduction: an edge is left out when a
    // behaviour in between suppresses the lower one and is suppressed by the
    // higher one, which keeps the picture readable (the table lists all).
    for (h, l) in ran.suppression_graph(model).without_two_step_paths() {
        out.push_str(&format!("  b{h} -> b{l};\n"));
    }
    out.push_str("}\n");
    out
}
