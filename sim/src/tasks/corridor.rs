//! Is there a corridor of a given clearance from one point to another? A search on a grid of
//! [`CELL_PX`] cells (their centres), each with its exact clearance from the scene's
//! obstacles and walls: deterministic, and complete down to the grid's resolution (a
//! corridor whose free core is wider than √2 · [`CELL_PX`] is always found).
//!
//! Near its two end points (within the required clearance plus a cell) a cell only needs the
//! clearance the end point itself has (less [`ENDPOINT_SLACK_PX`]), capped by the required
//! one: the object is already there at the start and must be there at the target, and those
//! poses are checked on their own.

use dom_proto::{Point, Scene};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Grid cell size, px.
pub const CELL_PX: f64 = 2.0;
/// A cell closer than this to an obstacle is never part of a corridor, px.
pub const MIN_CLEARANCE_PX: f64 = 2.0;
/// What an end point's neighbourhood may lack of the end point's own clearance, px.
pub const ENDPOINT_SLACK_PX: f64 = 0.5;

/// The result of a corridor search.
pub enum Corridor {
    /// A path (cell centres, from the start to the goal) keeping the required clearance.
    Found(Vec<Point>),
    /// Only narrower corridors: the widest way to the goal keeps `bottleneck_px` (a
    /// clearance, so it goes through a gap about twice as wide).
    TooNarrow { bottleneck_px: f64 },
    /// No way at all (not even [`MIN_CLEARANCE_PX`]).
    None,
}

struct Grid<'s> {
    scene: &'s Scene,
    nx: usize,
    ny: usize,
    clearance: Vec<f32>,
}

impl<'s> Grid<'s> {
    fn new(scene: &'s Scene) -> Grid<'s> {
        let nx = (scene.width / CELL_PX).ceil().max(1.0) as usize;
        let ny = (scene.height / CELL_PX).ceil().max(1.0) as usize;
        Grid {
            scene,
            nx,
            ny,
            clearance: vec![f32::NAN; nx * ny],
        }
    }
    fn centre(&self, i: usize) -> Point {
        Point::new(
            ((i % self.nx) as f64 + 0.5) * CELL_PX,
            ((i / self.nx) as f64 + 0.5) * CELL_PX,
        )
    }
    fn cell(&self, p: Point) -> usize {
        let ix = ((p.x / CELL_PX).floor().max(0.0) as usize).min(self.nx - 1);
        let iy = ((p.y / CELL_PX).floor().max(0.0) as usize).min(self.ny - 1);
        iy * self.nx + ix
    }
    fn clear(&mut self, i: usize) -> f64 {
        if self.clearance[i].is_nan() {
            self.clearance[i] = self.scene.clearance(self.centre(i)).0 as f32;
        }
        self.clearance[i] as f64
    }
    fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (x, y) = ((i % self.nx) as i64, (i / self.nx) as i64);
        const D: [(i64, i64, f64); 8] = [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, std::f64::consts::SQRT_2),
            (1, -1, std::f64::consts::SQRT_2),
            (-1, 1, std::f64::consts::SQRT_2),
            (-1, -1, std::f64::consts::SQRT_2),
        ];
        D.iter().filter_map(move |&(dx, dy, len)| {
            let (a, b) = (x + dx, y + dy);
            (a >= 0 && b >= 0 && (a as usize) < self.nx && (b as usize) < self.ny)
                .then(|| ((b as usize) * self.nx + a as usize, len * CELL_PX))
        })
    }
}

#[derive(PartialEq)]
struct Item(f64, usize);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        self.0.total_cmp(&o.0).then(o.1.cmp(&self.1))
    }
}

/// Searches a corridor keeping `clearance` px from `start` to `goal` (module docs).
pub fn search(scene: &Scene, start: Point, goal: Point, clearance: f64) -> Corridor {
    let mut g = Grid::new(scene);
    let ends = [
        (start, scene.clearance(start).0),
        (goal, scene.clearance(goal).0),
    ];
    let (s, t) = (g.cell(start), g.cell(goal));
    // the value of a cell: its clearance, or +∞ near an end point where it has enough
    let value = |g: &mut Grid, i: usize| -> f64 {
        let c = g.clear(i);
        let p = g.centre(i);
        let relaxed = ends.iter().any(|&(e, ce)| {
            p.dist(e) <= clearance + CELL_PX && c >= clearance.min(ce) - ENDPOINT_SLACK_PX
        });
        if i == s || i == t || relaxed {
            f64::INFINITY
        } else {
            c
        }
    };
    // widest path (max-min clearance): Dijkstra on the bottleneck
    let mut best = vec![f64::NEG_INFINITY; g.nx * g.ny];
    let mut heap = BinaryHeap::new();
    best[s] = f64::INFINITY;
    heap.push(Item(f64::INFINITY, s));
    let mut bottleneck = None;
    while let Some(Item(b, i)) = heap.pop() {
        if b < best[i] {
            continue;
        }
        if i == t {
            bottleneck = Some(b);
            break;
        }
        let next: Vec<(usize, f64)> = g.neighbours(i).collect();
        for (j, _) in next {
            let v = value(&mut g, j);
            if v < MIN_CLEARANCE_PX {
                continue;
            }
            let nb = b.min(v);
            if nb > best[j] {
                best[j] = nb;
                heap.push(Item(nb, j));
            }
        }
    }
    match bottleneck {
        None => Corridor::None,
        Some(b) if b < clearance => Corridor::TooNarrow { bottleneck_px: b },
        Some(_) => Corridor::Found(shortest(&mut g, s, t, clearance, &value, start, goal)),
    }
}

/// The shortest grid path from `s` to `t` over cells of value ≥ `clearance` (one exists),
/// from `start` to `goal` exactly.
fn shortest(
    g: &mut Grid,
    s: usize,
    t: usize,
    clearance: f64,
    value: &dyn Fn(&mut Grid, usize) -> f64,
    start: Point,
    goal: Point,
) -> Vec<Point> {
    let n = g.nx * g.ny;
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    let gp = g.centre(t);
    dist[s] = 0.0;
    heap.push(Item(-g.centre(s).dist(gp), s));
    while let Some(Item(_, i)) = heap.pop() {
        if i == t {
            break;
        }
        let next: Vec<(usize, f64)> = g.neighbours(i).collect();
        for (j, len) in next {
            if value(g, j) < clearance {
                continue;
            }
            let d = dist[i] + len;
            if d < dist[j] {
                dist[j] = d;
                prev[j] = i;
                heap.push(Item(-(d + g.centre(j).dist(gp)), j));
            }
        }
    }
    let mut cells = vec![t];
    while let Some(&c) = cells.last() {
        if c == s || prev[c] == usize::MAX {
            break;
        }
        cells.push(prev[c]);
    }
    cells.reverse();
    let mut out = vec![start];
    out.extend(
        cells
            .iter()
            .skip(1)
            .take(cells.len().saturating_sub(2))
            .map(|&c| g.centre(c)),
    );
    out.push(goal);
    out
}
