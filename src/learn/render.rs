//! The learner's outputs: the learned spec as text, and the learning curve
//! as an SVG plot.

use super::LearnedAction;
use crate::model::{Model, Origin};

/// The rules of one learned action as spec text, one per line, each with
/// its support.
pub fn rules_text(model: &Model, la: &LearnedAction, indent: &str) -> String {
    let mut out = String::new();
    for r in &la.rules {
        let rule = r.to_rule(model, Origin::Action);
        let e = &r.evidence;
        let why = if r.firm {
            String::new()
        } else if r.unfair {
            format!(
                "; possible: tried again and again without it in {} of the {} (episode, state) pairs that could tell, so its chance depends on what the state does not show",
                e.refuted, e.testable
            )
        } else if let Some(stuck) = r.stuck {
            format!(
                "; possible: the action changed nothing and moved no reading in {} where it applies",
                crate::text::count(stuck, "sample", "samples")
            )
        } else if r.unmet {
            format!(
                "; possible: missions met it in {} (mission, state) pairs and saw its outcome in {}, rate there at least {:.3} at 95%",
                e.mission_pairs,
                e.mission_hits,
                crate::learn::wilson_lower(e.mission_hits, e.mission_pairs)
            )
        } else if e.hits == 0 && e.drawn_hits > 0 {
            format!(
                "; possible: seen only from drawn starts ({}), never in the {} reached by acting",
                crate::text::count(e.drawn_hits, "sample", "samples"),
                crate::text::count(e.pairs, "(episode, state) pair", "(episode, state) pairs")
            )
        } else {
            format!(
                "; possible: seen in {} of {} (episode, state) pairs, rate at least {:.3} at 95%",
                e.hits,
                e.pairs,
                e.lower_rate()
            )
        };
        // Claims some samples contradicted (within `Tuning::claim_confidence`).
        let exceptions: String = r
            .magnitudes
            .iter()
            .filter(|(_, agree, n)| agree < n)
            .map(|(m, agree, n)| {
                format!(
                    "; {} {} held in {agree} of {n}",
                    m.dir.word(),
                    model.quantity_name(m.quantity)
                )
            })
            .collect();
        // With rates the counts are the rule's `rate K of N`; the comment says what qualifies them.
        let notes = if rule.rate.is_some() {
            format!("{exceptions}{why}")
        } else {
            format!("; support: {} of {} samples{exceptions}{why}", r.support, r.relevant)
        };
        let comment = match notes.strip_prefix("; ") {
            Some(notes) => format!("  // {notes}"),
            None => String::new(),
        };
        out.push_str(&format!("{indent}{}{comment}\n", model.rule_text(&rule)));
    }
    out
}

/// The input spec with every learned action's rules written into its
/// declaration (`action turn_right` becomes `action turn_right { ... }`);
/// everything else, comments included, is kept as written.
pub fn learned_spec(model: &Model, text: &str, learned: &[LearnedAction], header: &str) -> String {
    let mut spans: Vec<(usize, &LearnedAction)> = learned
        .iter()
        .map(|la| (model.action(la.action).span.end, la))
        .collect();
    spans.sort_by_key(|s| std::cmp::Reverse(s.0));
    let mut out = text.to_string();
    for (end, la) in spans {
        let block = format!(
            " {{  // learned from {} samples ({} without change, {} explained by the designer's events, {} left unexplained)\n{}}}",
            la.samples,
            la.no_change,
            la.by_designer,
            la.unexplained,
            rules_text(model, la, "  ")
        );
        out.insert_str(end, &block);
    }
    let mut head = String::new();
    for line in header.lines() {
        head.push_str("// ");
        head.push_str(line);
        head.push('\n');
    }
    head + &out
}

/// The learned invariants as spec lines, after a comment that says where they come from (empty
/// when there are none).
pub fn invariants_text(model: &Model, invariants: &[super::invariants::LearnedInvariant]) -> String {
    if invariants.is_empty() {
        return String::new();
    }
    let mut out = String::from(
        "\n// Invariants learned from the recorded states: each held in every state recorded with its\n\
         // condition, and each value it leaves out would have been met by chance with probability under 1e-6.\n",
    );
    for inv in invariants {
        out.push_str(&inv.text(model));
        out.push('\n');
    }
    out
}

/// A legend entry of the curve plot at height `ly`: a short line in the series' style and its label.
fn legend(x: f64, ly: f64, style: &str, label: &str) -> String {
    format!(
        "<line x1=\"{0:.1}\" y1=\"{ly:.1}\" x2=\"{1:.1}\" y2=\"{ly:.1}\" {style}/><text x=\"{2:.1}\" y=\"{3:.1}\">{label}</text>\n",
        x + 10.0,
        x + 30.0,
        x + 35.0,
        ly + 4.0
    )
}

/// One point of a learning curve.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CurvePoint {
    pub samples: u64,
    pub recall: f64,
    pub precision: f64,
}

/// Samples (log scale) against recall and precision, with the hand-written
/// spec's values as dashed lines when given.
pub fn curve_svg(
    points: &[CurvePoint],
    reference: Option<(f64, f64)>,
    closed_loop: &[(u64, f64)],
    title: &str,
) -> String {
    let (w, h) = (640.0, 380.0);
    let (left, right, top, bottom) = (60.0, 170.0, 40.0, 50.0);
    let pw = w - left - right;
    let ph = h - top - bottom;
    let xs: Vec<f64> = points.iter().map(|p| (p.samples.max(1) as f64).log10()).collect();
    let loop_xs: Vec<f64> = closed_loop.iter().map(|&(n, _)| (n.max(1) as f64).log10()).collect();
    let x_lo = xs.iter().chain(&loop_xs).cloned().fold(f64::INFINITY, f64::min).floor();
    let x_hi = xs
        .iter()
        .chain(&loop_xs)
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .max(x_lo + 1.0);
    let px = |x: f64| left + (x - x_lo) / (x_hi - x_lo) * pw;
    let py = |y: f64| top + (1.0 - y) * ph;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n<text x=\"{}\" y=\"22\" font-size=\"14\">{}</text>\n",
        left,
        crate::svg::escape(title)
    );
    // Axes and grid.
    for k in 0..=5 {
        let y = k as f64 / 5.0;
        s.push_str(&format!(
            "<line x1=\"{left}\" y1=\"{0:.1}\" x2=\"{1:.1}\" y2=\"{0:.1}\" stroke=\"#ddd\"/><text x=\"{2}\" y=\"{3:.1}\" text-anchor=\"end\">{4:.1}</text>\n",
            py(y),
            left + pw,
            left - 6.0,
            py(y) + 4.0,
            y
        ));
    }
    let mut e = x_lo;
    while e <= x_hi + 1e-9 {
        s.push_str(&format!(
            "<line x1=\"{0:.1}\" y1=\"{top}\" x2=\"{0:.1}\" y2=\"{1:.1}\" stroke=\"#ddd\"/><text x=\"{0:.1}\" y=\"{2:.1}\" text-anchor=\"middle\">{3}</text>\n",
            px(e),
            top + ph,
            top + ph + 16.0,
            10f64.powf(e).round()
        ));
        e += 1.0;
    }
    s.push_str(&format!(
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">training samples (log scale)</text>\n",
        left + pw / 2.0,
        h - 12.0
    ));
    let series = [("recall", "#1f77b4"), ("precision", "#d62728")];
    for (k, (name, colour)) in series.iter().enumerate() {
        let pts: Vec<String> = points
            .iter()
            .zip(&xs)
            .map(|(p, &x)| {
                let y = if k == 0 { p.recall } else { p.precision };
                format!("{:.1},{:.1}", px(x), py(y))
            })
            .collect();
        s.push_str(&format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\"/>\n",
            pts.join(" ")
        ));
        for p in &pts {
            let (cx, cy) = p.split_once(',').unwrap_or(("0", "0"));
            s.push_str(&format!(
                "<circle cx=\"{cx}\" cy=\"{cy}\" r=\"3\" fill=\"{colour}\"/>\n"
            ));
        }
        let ly = top + 10.0 + 20.0 * k as f64;
        s.push_str(&legend(
            left + pw,
            ly,
            &format!("stroke=\"{colour}\" stroke-width=\"2\""),
            &format!("learned: {name}"),
        ));
        if let Some((r, p)) = reference {
            let y = if k == 0 { r } else { p };
            s.push_str(&format!(
                "<line x1=\"{left}\" y1=\"{0:.1}\" x2=\"{1:.1}\" y2=\"{0:.1}\" stroke=\"{colour}\" stroke-dasharray=\"6 4\"/>\n",
                py(y),
                left + pw
            ));
            let ly = ly + 40.0;
            s.push_str(&legend(
                left + pw,
                ly,
                &format!("stroke=\"{colour}\" stroke-dasharray=\"6 4\""),
                &format!("hand-written: {name}"),
            ));
        }
    }
    if !closed_loop.is_empty() {
        // The validation gate's success after each round: closed-loop success against samples.
        let colour = "#2ca02c";
        let pts: Vec<(f64, f64)> = closed_loop
            .iter()
            .zip(&loop_xs)
            .map(|(&(_, y), &x)| (px(x), py(y)))
            .collect();
        let line: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
        s.push_str(&format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" stroke-dasharray=\"2 2\"/>\n",
            line.join(" ")
        ));
        for (x, y) in &pts {
            s.push_str(&format!(
                "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"6\" height=\"6\" fill=\"{colour}\"/>\n",
                x - 3.0,
                y - 3.0
            ));
        }
        let ly = top + 100.0;
        s.push_str(&legend(
            left + pw,
            ly,
            &format!("stroke=\"{colour}\" stroke-width=\"2\" stroke-dasharray=\"2 2\""),
            "gate: success",
        ));
    }
    s.push_str(&format!(
        "<rect x=\"{left}\" y=\"{top}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"#444\"/>\n</svg>\n"
    ));
    s
}
