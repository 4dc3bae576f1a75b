//! Path planning: A* over an occupancy grid of the known map, inflated by
//! the rover's radius, with waypoints where the path turns.

use nalgebra::Point2;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Grid resolution (m).
pub const CELL: f64 = 0.25;
/// Extra clearance around rocks (m).
pub const MARGIN: f64 = 0.15;

pub struct Grid {
    nx: usize,
    ny: usize,
    blocked: Vec<bool>,
}

/// A disc the planner keeps a body away from: centre and radius (m).
pub type Obstacle = (Point2<f64>, f64);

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
        // Keep the body off the terrain's edge.
        let edge = body_radius + edge_clearance;
        for y in 0..ny {
            for x in 0..nx {
                let (px, py) = (x as f64 * CELL, y as f64 * CELL);
                if px < edge || py < edge || px > width - edge || py > height - edge {
                    blocked[y * nx + x] = true;
                }
            }
        }
        for &(center, radius) in obstacles {
            let reach = radius + body_radius + MARGIN;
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
                    let c = Point2::new(x as f64 * CELL, y as f64 * CELL);
                    if (c - center).norm() < reach {
                        blocked[y * nx + x] = true;
                    }
                }
            }
        }
        Grid { nx, ny, blocked }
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
        let own = self.cell(from);
        let (sx, sy) = self.nearest_free(own)?;
        let escape = (own != (sx, sy)).then(|| Point2::new(sx as f64 * CELL, sy as f64 * CELL));
        let (gx, gy) = self.cell(to);
        let goal_free = self.free(gx, gy);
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
            if (x, y) == (gx, gy) || (!goal_free && x.abs_diff(gx) <= 1 && y.abs_diff(gy) <= 1) {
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
                if !self.free(nx, ny) || (dx != 0 && dy != 0 && (!self.free(x, ny) || !self.free(nx, y))) {
                    continue;
                }
                let j = idx(nx, ny);
                let ng = g[i] + cost;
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
        let mut way = self.smooth(&pts, to);
        // From inside a rock's clearance (just after a contact), first get
        // out of it.
        if let Some(e) = escape {
            way.insert(0, e);
        }
        Some(way)
    }

    fn nearest_free(&self, (x, y): (usize, usize)) -> Option<(usize, usize)> {
        if self.free(x, y) {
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
                        && self.free(nx as usize, ny as usize)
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
        let n = ((b - a).norm() / (CELL / 2.0)).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let p = a + (b - a) * (k as f64 / n as f64);
            let (x, y) = self.cell(p);
            self.free(x, y)
        })
    }

    /// Keeps the waypoints needed for straight, free legs (string pulling).
    fn smooth(&self, pts: &[Point2<f64>], to: Point2<f64>) -> Vec<Point2<f64>> {
        let mut out = Vec::new();
        let mut i = 0;
        while i + 1 < pts.len() {
            let mut j = pts.len() - 1;
            while j > i + 1 && !self.line_free(pts[i], pts[j]) {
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
