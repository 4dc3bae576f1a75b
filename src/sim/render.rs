//! A run as an SVG picture: terrain, known and unknown rocks, contacts,
//! planned paths, the trajectory coloured by the firing behaviour, the
//! start, the object and the goal.

use super::plant::Log;
use super::world::World;
use crate::model::Model;
use crate::ran::Ran;

const PALETTE: [&str; 12] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
    "#393b79", "#637939",
];

/// The picture of a run. `model` is the spec the network runs on.
pub fn svg(_model: &Model, ran: &Ran, world: &World, log: &Log, title: &str) -> String {
    let scale = 30.0;
    let legend_w = 260.0;
    let (w, h) = (world.width * scale, world.height * scale);
    // SVG's y grows downwards; the world's upwards.
    let x = |v: f64| format!("{:.1}", v * scale);
    let y = |v: f64| format!("{:.1}", h - v * scale);
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0}\" height=\"{:.0}\" viewBox=\"0 0 {:.0} {:.0}\" font-family=\"Helvetica, Arial, sans-serif\" font-size=\"11\">\n",
        w + legend_w,
        h + 24.0,
        w + legend_w,
        h + 24.0
    );
    out.push_str(&format!(
        "<rect x=\"0\" y=\"0\" width=\"{:.0}\" height=\"{:.0}\" fill=\"#f3ead8\" stroke=\"#8a7a5a\"/>\n",
        w, h
    ));
    for r in &world.rocks {
        let style = if r.known {
            "fill=\"#8d8d8d\" stroke=\"#555\""
        } else {
            "fill=\"none\" stroke=\"#555\" stroke-dasharray=\"4 3\""
        };
        out.push_str(&format!(
            "<circle cx=\"{}\" cy=\"{}\" r=\"{:.1}\" {style}/>\n",
            x(r.center.x),
            y(r.center.y),
            r.radius * scale
        ));
    }
    for plan in &log.plans {
        let pts: Vec<String> = plan.iter().map(|p| format!("{},{}", x(p.x), y(p.y))).collect();
        out.push_str(&format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"#4a90d9\" stroke-width=\"1\" stroke-dasharray=\"2 3\" opacity=\"0.7\"/>\n",
            pts.join(" ")
        ));
    }
    // The trajectory, one polyline per run of the same behaviour.
    let mut i = 0;
    let traj = &log.trajectory;
    while i + 1 < traj.len() {
        let b = traj[i + 1].1;
        let mut j = i + 1;
        while j + 1 < traj.len() && traj[j + 1].1 == b {
            j += 1;
        }
        let pts: Vec<String> = traj[i..=j]
            .iter()
            .map(|(p, _)| format!("{},{}", x(p.x), y(p.y)))
            .collect();
        let colour = b.map(|b| PALETTE[b % PALETTE.len()]).unwrap_or("#000");
        out.push_str(&format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"2.5\"/>\n",
            pts.join(" ")
        ));
        i = j;
    }
    for c in &log.contacts {
        out.push_str(&format!(
            "<g stroke=\"#c0392b\" stroke-width=\"2\"><line x1=\"{a}\" y1=\"{b}\" x2=\"{c}\" y2=\"{d}\"/><line x1=\"{a}\" y1=\"{d}\" x2=\"{c}\" y2=\"{b}\"/></g>\n",
            a = x(c.x - 0.15),
            b = y(c.y - 0.15),
            c = x(c.x + 0.15),
            d = y(c.y + 0.15)
        ));
    }
    let marker = |p: nalgebra::Point2<f64>, fill: &str, label: &str| {
        format!(
            "<circle cx=\"{}\" cy=\"{}\" r=\"7\" fill=\"{fill}\" stroke=\"#000\"/><text x=\"{:.1}\" y=\"{:.1}\">{label}</text>\n",
            x(p.x),
            y(p.y),
            p.x * scale + 9.0,
            h - p.y * scale - 9.0
        )
    };
    for (k, p) in log.adapted.iter().enumerate() {
        out.push_str(&format!(
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"12\" height=\"12\" fill=\"#8e44ad\" stroke=\"#000\" transform=\"rotate(45 {:.1} {:.1})\"/><text x=\"{:.1}\" y=\"{:.1}\">adapted ({})</text>\n",
            p.x * scale - 6.0,
            h - p.y * scale - 6.0,
            p.x * scale,
            h - p.y * scale,
            p.x * scale + 10.0,
            h - p.y * scale + 16.0,
            k + 1
        ));
    }
    out.push_str(&marker(world.start, "#ffffff", "start"));
    out.push_str(&marker(world.object, "#f1c40f", "object"));
    out.push_str(&marker(world.goal, "#27ae60", "goal (lander)"));
    legend(&mut out, ran, log, title, w + 12.0);
    out.push_str("</svg>\n");
    out
}

/// The title, the behaviours' colours and the key, right of the terrain.
fn legend(out: &mut String, ran: &Ran, log: &Log, title: &str, lx: f64) {
    out.push_str(&format!(
        "<text x=\"{lx:.0}\" y=\"18\" font-weight=\"bold\">{}</text>\n",
        crate::svg::escape(title)
    ));
    for (k, b) in ran.behaviours.iter().enumerate() {
        let ly = 40.0 + 16.0 * k as f64;
        out.push_str(&format!(
            "<rect x=\"{lx:.0}\" y=\"{:.0}\" width=\"14\" height=\"4\" fill=\"{}\"/><text x=\"{:.0}\" y=\"{:.0}\">{}</text>\n",
            ly - 4.0,
            PALETTE[k % PALETTE.len()],
            lx + 20.0,
            ly,
            crate::svg::escape(&b.name)
        ));
    }
    let ly = 48.0 + 16.0 * ran.behaviours.len() as f64;
    out.push_str(&format!(
        "<text x=\"{lx:.0}\" y=\"{ly:.0}\">grey: known rock; dashed: unknown rock</text>\n<text x=\"{lx:.0}\" y=\"{:.0}\">red x: contact; blue dashes: planned path</text>\n",
        ly + 16.0
    ));
    if !log.adapted.is_empty() {
        out.push_str(&format!(
            "<text x=\"{lx:.0}\" y=\"{:.0}\">purple diamond: an adaptation (repair or</text>\n<text x=\"{lx:.0}\" y=\"{:.0}\">relearning); colours: the behaviours'</text>\n<text x=\"{lx:.0}\" y=\"{:.0}\">numbers in the network then running</text>\n",
            ly + 32.0,
            ly + 46.0,
            ly + 60.0
        ));
    }
    out.push_str(&format!(
        "<rect x=\"{lx:.0}\" y=\"{:.0}\" width=\"14\" height=\"4\" fill=\"#000\"/><text x=\"{:.0}\" y=\"{:.0}\">no behaviour firing (exploring, probing)</text>\n",
        ly + 78.0,
        lx + 20.0,
        ly + 82.0
    ));
}
