//! Path planning: A* over an occupancy grid of the known map, inflated by
//! the rover's radius, with waypoints where the path turns. Cells within a
//! rock's clearance are blocked; where no way keeps every clearance, a second
//! search may cross clearances (never a rock itself), as little as it can.

use nalgebra::Point2;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Grid resolution (m).
pub const CELL: f64 = 0.25;
/// Extra clearance around rocks (m).
pub const MARGIN: f64 = 0.15;
/// When the target's own cell is blocked (it lies within a rock's clearance), a path may end at a
/// free cell this near it (m): within the 0.5 m a rover needs to reach it.
pub const GOAL_NEAR: f64 = 0.4;

/// How near a rock's surface (or the terrain's edge) a body may pass on a path that crosses a
/// clearance (m): beyond the 2 cm a rover's touch sensors sense.
pub const HARD_GAP: f64 = 0.05;
/// What a step into a cell within a clearance costs, as a multiple of a step on free ground: a
/// path crosses clearances only where it must, and by the shortest way.
const CLEARANCE_STEP_COST: u64 = 8;

pub struct Grid {
    nx: usize,
    ny: usize,
    /// Within a clearance (or worse).
    blocked: Vec<bool>,
    /// Where the body would come within [`HARD_GAP`] of a rock or the edge.
    hard: Vec<bool>,
    /// The terrain, the body and the obstacles' discs (centre, radius), for the escape leg's
    /// geometry: the rocks, and the lander while the rover does not carry the object
    /// (`plant::LANDER_KEEP_OUT`), so that a way out of its keep-out heads away from it too.
    width: f64,
    height: f64,
    body_radius: f64,
    rocks: Vec<(Point2<f64>, f64)>,
}

/// A surface nearer the body than this (m) is one the escape leg must head away from.
pub const ESCAPE_NEAR: f64 = 0.3;
/// The most the escape leg may turn from straight away from such a surface (degrees): with a
/// bearing held within the +-4 degree band, driving it still opens the gap at once.
pub const ESCAPE_MAX_ANGLE: f64 = 60.0;

/// A disc the planner keeps a body away from: centre, radius and the extra clearance it keeps
/// beyond [`MARGIN`] (m).
pub type Obstacle = (Point2<f64>, f64, f64);

impl Grid {
    /// The grid of a `width` x `height` terrain for a round body of
    /// `body_radius`, with `obstacles` blocked (each grown by the body and
    /// [`MARGIN`]). The planner knows only geometry, not worlds.
    pub fn new(width: f64, height: f64, body_radius: f64, obstacles: &[Obstacle]) -> Grid {
        Grid::with_edge(width, height, body_radius, MARGIN, obstacles)
    }

    /// As [`Grid::new`], keeping the body `edge_clearance` (m) rather than [`MARGIN`] off the
    /// terrain's edge: a rover's own planner keeps well clear of walls, which its map cannot learn
    /// from (docs/simulator.md).
    pub fn with_edge(width: f64, height: f64, body_radius: f64, edge_clearance: f64, obstacles: &[Obstacle]) -> Grid {
        let nx = (width / CELL).ceil() as usize + 1;
        let ny = (height / CELL).ceil() as usize + 1;
        let mut blocked = vec![false; nx * ny];
        let mut hard = vec![false; nx * ny];
        // Keep the body off the terrain's edge.
        for y in 0..ny {
            for x in 0..nx {
                let (px, py) = (x as f64 * CELL, y as f64 * CELL);
                let off = px.min(py).min(width - px).min(height - py) - body_radius;
                blocked[y * nx + x] = off < edge_clearance;
                hard[y * nx + x] = off < HARD_GAP;
            }
        }
        for &(center, radius, extra) in obstacles {
            let reach = radius + extra + body_radius + MARGIN;
            let hard_reach = radius + body_radius + HARD_GAP;
            let (x0, x1) = (
                ((center.x - reach) / CELL).floor().max(0.0) as usize,
                ((center.x + reach) / CELL).ceil() as usize,
            );
            let (y0, y1) = (
                ((center.y - reach) / CELL).floor().max(0.0) as usize,
                ((center.y + reach) / CELL).ceil() as usize,
            );
            for y in y0..=y1.min(ny - 1) {
                for x in x0..=x1.min(nx - 1) {
                    let d = (Point2::new(x as f64 * CELL, y as f64 * CELL) - center).norm();
                    blocked[y * nx + x] |= d < reach;
                    hard[y * nx + x] |= d < hard_reach;
                }
            }
        }
        Grid {
            nx,
            ny,
            blocked,
            hard,
            width,
            height,
            body_radius,
            rocks: obstacles.iter().map(|&(c, r, _)| (c, r)).collect(),
        }
    }

    fn cell(&self, p: Point2<f64>) -> (usize, usize) {
        (
            ((p.x / CELL).round().max(0.0) as usize).min(self.nx - 1),
            ((p.y / CELL).round().max(0.0) as usize).min(self.ny - 1),
        )
    }

    fn free(&self, x: usize, y: usize) -> bool {
        !self.blocked[y * self.nx + x]
    }

    /// A path from `from` to `to` as waypoints (ending at `to`), or `None`.
    /// A start inside an inflated rock (the rover touching it) searches
    /// from the nearest free cell.
    pub fn plan(&self, from: Point2<f64>, to: Point2<f64>) -> Option<Vec<Point2<f64>>> {
        self.search(from, to, false)
    }

    /// As [`Grid::plan`], but where no way keeps every clearance (the body in a pocket the
    /// clearances close, or the target within one), a way that crosses them, never nearer a rock
    /// or the edge than [`HARD_GAP`], and through as few clearance cells as it can.
    pub fn plan_through_clearances(&self, from: Point2<f64>, to: Point2<f64>) -> Option<Vec<Point2<f64>>> {
        self.search(from, to, true)
    }

    fn search(&self, from: Point2<f64>, to: Point2<f64>, cross: bool) -> Option<Vec<Point2<f64>>> {
        let open_cell = |x: usize, y: usize| {
            if cross {
                !self.hard[y * self.nx + x]
            } else {
                self.free(x, y)
            }
        };
        let own = self.cell(from);
        let (sx, sy) = self.nearest(own, open_cell)?;
        let (sx, sy) = if (sx, sy) == own || self.leaves_straight(from, Point2::new(sx as f64 * CELL, sy as f64 * CELL))
        {
            (sx, sy)
        } else {
            self.escape(from, open_cell).unwrap_or((sx, sy))
        };
        let escape = (own != (sx, sy)).then(|| Point2::new(sx as f64 * CELL, sy as f64 * CELL));
        let (gx, gy) = self.cell(to);
        let goal_free = open_cell(gx, gy);
        let idx = |x: usize, y: usize| y * self.nx + x;
        let h = |x: usize, y: usize| {
            let (dx, dy) = ((x as f64 - gx as f64).abs(), (y as f64 - gy as f64).abs());
            // Octile distance, in thousandths of a cell, as an integer.
            ((dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy)) * 1000.0) as u64
        };
        let mut g = vec![u64::MAX; self.nx * self.ny];
        let mut parent = vec![usize::MAX; self.nx * self.ny];
        let mut open = BinaryHeap::new();
        g[idx(sx, sy)] = 0;
        open.push(Reverse((h(sx, sy), idx(sx, sy))));
        let mut found = None;
        while let Some(Reverse((_, i))) = open.pop() {
            let (x, y) = (i % self.nx, i / self.nx);
            let near_goal = || (Point2::new(x as f64 * CELL, y as f64 * CELL) - to).norm() <= GOAL_NEAR;
            if (x, y) == (gx, gy) || (!goal_free && near_goal()) {
                found = Some(i);
                break;
            }
            for (dx, dy, cost) in [
                (1i64, 0i64, 1000u64),
                (-1, 0, 1000),
                (0, 1, 1000),
                (0, -1, 1000),
                (1, 1, 1414),
                (1, -1, 1414),
                (-1, 1, 1414),
                (-1, -1, 1414),
            ] {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx < 0 || ny < 0 || nx >= self.nx as i64 || ny >= self.ny as i64 {
                    continue;
                }
                let (nx, ny) = (nx as usize, ny as usize);
                if !open_cell(nx, ny) || (dx != 0 && dy != 0 && (!open_cell(x, ny) || !open_cell(nx, y))) {
                    continue;
                }
                let j = idx(nx, ny);
                let ng = g[i]
                    + if self.free(nx, ny) {
                        cost
                    } else {
                        cost * CLEARANCE_STEP_COST
                    };
                if ng < g[j] {
                    g[j] = ng;
                    parent[j] = i;
                    open.push(Reverse((ng + h(nx, ny), j)));
                }
            }
        }
        let mut i = found?;
        let mut cells = vec![i];
        while parent[i] != usize::MAX {
            i = parent[i];
            cells.push(i);
        }
        cells.reverse();
        let pts: Vec<Point2<f64>> = cells
            .iter()
            .map(|&c| Point2::new((c % self.nx) as f64 * CELL, (c / self.nx) as f64 * CELL))
            .collect();
        let mut way = self.smooth(&pts, to, cross);
        // From inside a rock's clearance (just after a contact), first get
        // out of it.
        if let Some(e) = escape {
            way.insert(0, e);
        }
        Some(way)
    }

    /// Whether the straight leg from `from` to `to` heads away from every surface nearer than
    /// [`ESCAPE_NEAR`] (within [`ESCAPE_MAX_ANGLE`] of straight away) and never comes nearer any
    /// rock or edge than it starts or [`HARD_GAP`]. (Checking the leg driven 5 degrees to either
    /// side too was measured and not kept: docs/learning.md, session 21.)
    fn leaves_straight(&self, from: Point2<f64>, to: Point2<f64>) -> bool {
        let r = self.body_radius;
        // Each surface as (gap, outward normal) at a point.
        let surfaces = |p: Point2<f64>| {
            let walls = [
                (p.x - r, nalgebra::Vector2::new(1.0, 0.0)),
                (self.width - p.x - r, nalgebra::Vector2::new(-1.0, 0.0)),
                (p.y - r, nalgebra::Vector2::new(0.0, 1.0)),
                (self.height - p.y - r, nalgebra::Vector2::new(0.0, -1.0)),
            ];
            let rocks = self.rocks.iter().map(move |&(c, rad)| {
                let d = p - c;
                let norm = d.norm().max(1e-9);
                (norm - rad - r, d / norm)
            });
            walls.into_iter().chain(rocks)
        };
        let start: Vec<(f64, nalgebra::Vector2<f64>)> = surfaces(from).collect();
        let min_cos = ESCAPE_MAX_ANGLE.to_radians().cos();
        let v = to - from;
        let len = v.norm();
        if len < 1e-9 {
            return false;
        }
        let u = v / len;
        let heads_away = start.iter().all(|&(gap, n)| gap >= ESCAPE_NEAR || u.dot(&n) >= min_cos);
        let n_steps = (len / 0.01).ceil() as usize;
        heads_away
            && (1..=n_steps).all(|k| {
                let p = from + v * (k as f64 / n_steps as f64);
                surfaces(p)
                    .zip(&start)
                    .all(|((gap, _), &(gap0, _))| gap >= gap0.min(HARD_GAP))
            })
    }

    /// Where a body inside a clearance (just after a contact) first heads: the nearest cell `ok`
    /// accepts, within 3 m, whose straight leg from `from` heads away from every surface nearer
    /// than [`ESCAPE_NEAR`] (within [`ESCAPE_MAX_ANGLE`] of straight away) and never comes nearer
    /// any rock or edge than it starts or [`HARD_GAP`]. The nearest cell alone may lie beside or
    /// beyond the rock just touched: a leg to it grazes the rock again, and where the map cannot
    /// learn from that contact (a wall, a rock whose clearance is used up) the rover would bump,
    /// back off and replan for ever (docs/simulator.md, "What a valid plan guarantees").
    fn escape(&self, from: Point2<f64>, ok: impl Fn(usize, usize) -> bool) -> Option<(usize, usize)> {
        let own = self.cell(from);
        let mut cells: Vec<(f64, Point2<f64>, (usize, usize))> = Vec::new();
        for dy in -12i64..=12 {
            for dx in -12i64..=12 {
                let (x, y) = (own.0 as i64 + dx, own.1 as i64 + dy);
                if x < 0 || y < 0 || x as usize >= self.nx || y as usize >= self.ny || !ok(x as usize, y as usize) {
                    continue;
                }
                let to = Point2::new(x as f64 * CELL, y as f64 * CELL);
                cells.push(((to - from).norm(), to, (x as usize, y as usize)));
            }
        }
        // Nearest first (a stable sort: ties in scan order), so that the leg is tested only until
        // one passes.
        cells.sort_by(|a, b| a.0.total_cmp(&b.0));
        cells
            .into_iter()
            .find(|&(_, to, _)| self.leaves_straight(from, to))
            .map(|(_, _, c)| c)
    }

    /// The nearest cell `ok` accepts, within 3 m.
    fn nearest(&self, (x, y): (usize, usize), ok: impl Fn(usize, usize) -> bool) -> Option<(usize, usize)> {
        if ok(x, y) {
            return Some((x, y));
        }
        for r in 1..12i64 {
            for dy in -r..=r {
                for dx in -r..=r {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx >= 0
                        && ny >= 0
                        && (nx as usize) < self.nx
                        && (ny as usize) < self.ny
                        && ok(nx as usize, ny as usize)
                    {
                        return Some((nx as usize, ny as usize));
                    }
                }
            }
        }
        None
    }

    /// Whether the straight segment stays in free cells.
    pub fn line_free(&self, a: Point2<f64>, b: Point2<f64>) -> bool {
        self.line_within(a, b, |x, y| self.free(x, y))
    }

    /// Whether every cell the straight segment passes is one `ok` accepts.
    fn line_within(&self, a: Point2<f64>, b: Point2<f64>, ok: impl Fn(usize, usize) -> bool) -> bool {
        let n = ((b - a).norm() / (CELL / 2.0)).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let p = a + (b - a) * (k as f64 / n as f64);
            let (x, y) = self.cell(p);
            ok(x, y)
        })
    }

    /// Keeps the waypoints needed for straight legs (string pulling): free legs, and where the
    /// path (`cross`) went through clearances, legs that cross them only where it did.
    fn smooth(&self, pts: &[Point2<f64>], to: Point2<f64>, cross: bool) -> Vec<Point2<f64>> {
        let free_pt = |p: &Point2<f64>| {
            let (x, y) = self.cell(*p);
            self.free(x, y)
        };
        let leg_ok = |i: usize, j: usize| {
            if cross && !pts[i..=j].iter().all(free_pt) {
                self.line_within(pts[i], pts[j], |x, y| !self.hard[y * self.nx + x])
            } else {
                self.line_free(pts[i], pts[j])
            }
        };
        let mut out = Vec::new();
        let mut i = 0;
        while i + 1 < pts.len() {
            let mut j = pts.len() - 1;
            while j > i + 1 && !leg_ok(i, j) {
                j -= 1;
            }
            out.push(pts[j]);
            i = j;
        }
        // End exactly at the target.
        if let Some(last) = out.last_mut() {
            *last = to;
        } else {
            out.push(to);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_target_within_a_clearance_is_reached_across_it_never_through_the_rock() {
        // A rock with 1 m of clearance earned, and a target 0.7 m off its surface: within the
        // clearance (0.3 + 0.15 + 1 m), so no way keeps it, but a body fits there.
        let rocks = [(Point2::new(5.0, 5.0), 0.5, 1.0)];
        let grid = Grid::new(12.0, 10.0, 0.3, &rocks);
        let (from, to) = (Point2::new(10.0, 8.0), Point2::new(6.2, 5.0));
        assert!(grid.plan(from, to).is_none(), "no way keeps the clearance");
        let way = grid.plan_through_clearances(from, to).expect("a way across it");
        assert_eq!(way.last(), Some(&to));
        let mut at = from;
        for &w in &way {
            let n = ((w - at).norm() / 0.01).ceil().max(1.0) as usize;
            for k in 0..=n {
                let p = at + (w - at) * (k as f64 / n as f64);
                let gap = (p - rocks[0].0).norm() - rocks[0].1 - 0.3;
                // Grid rounding may bring a leg up to half a cell's diagonal nearer.
                assert!(gap > HARD_GAP - CELL * 0.71, "{p:?} only {gap} m off the rock");
            }
            at = w;
        }
        // Without the clearance earned, the first search finds a way.
        let bare = Grid::new(12.0, 10.0, 0.3, &[(Point2::new(5.0, 5.0), 0.5, 0.0)]);
        assert!(bare.plan(from, to).is_some());
    }
}

#[cfg(test)]
mod escape_tests {
    use super::*;

    /// The gap between a body of radius 0.3 at `p` and the rock, or the nearest edge of a 12 x 10
    /// terrain.
    fn gap(p: Point2<f64>, rock: (Point2<f64>, f64)) -> f64 {
        let edge = p.x.min(p.y).min(12.0 - p.x).min(10.0 - p.y) - 0.3;
        ((p - rock.0).norm() - rock.1 - 0.3).min(edge)
    }

    /// Just after a contact with a rock whose clearance is used up (or with the edge), the plan's
    /// first leg opens the gap from the first step, even driven 4 degrees off its bearing: a rover
    /// that follows a valid plan never meets again what the map cannot learn from
    /// (docs/simulator.md, "What a valid plan guarantees"). The nearest free cell alone may lie
    /// beside the rock, and the leg to it graze it.
    #[test]
    fn the_first_leg_from_a_contact_heads_away_from_it() {
        let targets = [
            Point2::new(1.5, 1.5),
            Point2::new(10.5, 8.5),
            Point2::new(6.0, 8.8),
            Point2::new(6.0, 1.2),
        ];
        let mut checked = 0;
        let mut cases = Vec::new();
        // A rock in the open, and rocks near the edge, where the clearances and the edge's leave
        // few free cells near the rover.
        for centre in [
            Point2::new(6.0, 5.0),
            Point2::new(10.9, 5.0),
            Point2::new(1.2, 7.0),
            Point2::new(6.0, 9.0),
        ] {
            let rock = (centre, 0.5);
            for k in 0..72 {
                let a = f64::from(k) * 5f64.to_radians();
                let from = rock.0 + nalgebra::Vector2::new(a.cos(), a.sin()) * (rock.1 + 0.3 + 0.015);
                // Not wedged between the rock and the edge: no leg heads away from both.
                if from.x.min(from.y).min(12.0 - from.x).min(10.0 - from.y) - 0.3 < ESCAPE_NEAR {
                    continue;
                }
                cases.push((rock, from));
            }
        }
        for (rock, from) in cases {
            let grid = Grid::with_edge(12.0, 10.0, 0.3, 0.5, &[(rock.0, rock.1, 1.0)]);
            for &to in &targets {
                let Some(way) = grid.plan(from, to).or_else(|| grid.plan_through_clearances(from, to)) else {
                    continue;
                };
                let leg = way[0] - from;
                let g0 = gap(from, rock);
                for off in [-4f64, 0.0, 4.0] {
                    let (s, c) = off.to_radians().sin_cos();
                    let dir = nalgebra::Vector2::new(c * leg.x - s * leg.y, s * leg.x + c * leg.y).normalize();
                    // The first 5 cm of the leg, in steps of 1 mm: the gap only grows.
                    let mut last = g0;
                    for k in 1..=50 {
                        let g = gap(from + dir * (f64::from(k) * 0.001), rock);
                        assert!(
                            g > last,
                            "from {from:?} to {to:?}, {off} degrees off: gap {g} after {last}"
                        );
                        last = g;
                    }
                }
                checked += 1;
            }
        }
        assert!(checked > 200, "only {checked} plans");
    }
}
