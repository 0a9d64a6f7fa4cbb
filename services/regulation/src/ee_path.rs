//! Local end-effector paths σ_EE (§V-C): planning around obstacles on a small grid with A*
//! and shortcutting, and tracking by carrot following.

use crate::error::RegulationError;
use dom_proto::{Path, Point, Scene, Segment};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Cell size of the local planning grid, px.
pub const EE_GRID_PX: f64 = 4.0;

/// The planning window is the box around start and goal inflated by this, px (clipped to
/// the image).
pub const EE_PLAN_MARGIN_PX: f64 = 120.0;

/// Largest number of grid cells a plan may use (bounds the work of one control step).
pub const EE_MAX_CELLS: usize = 120_000;

/// Carrot distance ahead of the end-effector's projection on σ_EE, px.
pub const EE_LOOKAHEAD_PX: f64 = 15.0;

/// Proportional gain of the carrot follower, 1/s: speed = gain × distance to the carrot.
pub const EE_PATH_GAIN: f64 = 2.0;

/// An end-effector within this of σ_EE's end has reached it, px.
pub const EE_PATH_REACHED_PX: f64 = 3.0;

/// The time allowed to follow σ_EE is this many times its length over the cruise speed
/// (EE_LOOKAHEAD_PX · EE_PATH_GAIN), plus [`EE_PATH_TIME_SLACK_S`].
pub const EE_PATH_TIME_FACTOR: f64 = 3.0;

/// Extra time allowed to follow σ_EE, s.
pub const EE_PATH_TIME_SLACK_S: f64 = 2.0;

#[derive(Copy, Clone, PartialEq)]
struct Open {
    f: f64,
    cell: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        o.f.partial_cmp(&self.f)
            .unwrap_or(Ordering::Equal)
            .then_with(|| o.cell.cmp(&self.cell))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

struct Grid {
    origin: Point,
    nx: usize,
    ny: usize,
    free: Vec<bool>,
}

impl Grid {
    fn center(&self, c: usize) -> Point {
        let (ix, iy) = (c % self.nx, c / self.nx);
        self.origin
            + Point::new(
                (ix as f64 + 0.5) * EE_GRID_PX,
                (iy as f64 + 0.5) * EE_GRID_PX,
            )
    }
    fn cell_of(&self, p: Point) -> usize {
        let ix = (((p.x - self.origin.x) / EE_GRID_PX).floor().max(0.0) as usize).min(self.nx - 1);
        let iy = (((p.y - self.origin.y) / EE_GRID_PX).floor().max(0.0) as usize).min(self.ny - 1);
        iy * self.nx + ix
    }
}

/// Plans σ_EE from `start` to `goal` keeping `clearance_px` from every obstacle, px.
///
/// Grid A* (8-connected, cells of [`EE_GRID_PX`]) in the box around both points inflated by
/// [`EE_PLAN_MARGIN_PX`], then greedy shortcutting with clearance-checked segments. When the
/// end-effector is already inside the clearance band, the start cell and the cells near it
/// that are at least as clear as the start are usable (the path climbs out); a goal
/// inside it is replaced by the nearest free cell. Fails with [`RegulationError::EePath`]
/// for non-finite points, a window too large, or when no free cell connects.
pub fn plan_ee_path(
    scene: &Scene,
    start: Point,
    goal: Point,
    clearance_px: f64,
) -> Result<Path, RegulationError> {
    if !start.is_finite() || !goal.is_finite() {
        return Err(RegulationError::EePath("non-finite start or goal".into()));
    }
    let lo = Point::new(
        (start.x.min(goal.x) - EE_PLAN_MARGIN_PX).max(0.0),
        (start.y.min(goal.y) - EE_PLAN_MARGIN_PX).max(0.0),
    );
    let hi = Point::new(
        (start.x.max(goal.x) + EE_PLAN_MARGIN_PX).min(scene.width),
        (start.y.max(goal.y) + EE_PLAN_MARGIN_PX).min(scene.height),
    );
    if !(hi.x > lo.x && hi.y > lo.y) {
        return Err(RegulationError::EePath(
            "start and goal lie outside the image".into(),
        ));
    }
    let nx = ((hi.x - lo.x) / EE_GRID_PX).ceil().max(1.0) as usize;
    let ny = ((hi.y - lo.y) / EE_GRID_PX).ceil().max(1.0) as usize;
    if nx.saturating_mul(ny) > EE_MAX_CELLS {
        return Err(RegulationError::EePath(format!(
            "planning window of {nx}×{ny} cells is too large"
        )));
    }
    let mut grid = Grid {
        origin: lo,
        nx,
        ny,
        free: Vec::with_capacity(nx * ny),
    };
    // An end-effector already inside the clearance band (c₂ let it get that close while the
    // object was stuck) may leave it: near the start, cells at least as clear as the start
    // itself (less half a cell, the grid's resolution) are usable too, so the path can only
    // climb out of the band, never go deeper.
    let start_clearance = scene.clearance(start).0;
    let escape_radius = clearance_px + 2.0 * EE_GRID_PX;
    for c in 0..nx * ny {
        let p = grid.center(c);
        let clr = scene.clearance(p).0;
        let escape = p.dist(start) <= escape_radius
            && clr >= start_clearance - 0.5 * EE_GRID_PX
            && clr > 0.0;
        grid.free.push(clr >= clearance_px || escape);
    }
    let s = grid.cell_of(start);
    grid.free[s] = true;
    let g = nearest_free(&grid, grid.cell_of(goal), goal)
        .ok_or_else(|| RegulationError::EePath("no free cell near the goal".into()))?;
    let goal_pt = if scene.clearance(goal).0 >= clearance_px {
        goal
    } else {
        grid.center(g)
    };
    let cells = astar(&grid, s, g)
        .ok_or_else(|| RegulationError::EePath("no collision-free path in the window".into()))?;
    let mut pts = vec![start];
    pts.extend(cells.iter().skip(1).map(|&c| grid.center(c)));
    if cells.len() > 1 {
        pts.pop();
    }
    pts.push(goal_pt);
    let pts = shortcut(scene, &pts, clearance_px);
    Path::new(pts).map_err(|e| RegulationError::EePath(e.to_string()))
}

fn nearest_free(grid: &Grid, c: usize, target: Point) -> Option<usize> {
    if grid.free[c] {
        return Some(c);
    }
    grid.free
        .iter()
        .enumerate()
        .filter(|(_, &f)| f)
        .map(|(i, _)| (i, grid.center(i).dist_sq(target)))
        .min_by(|a, b| a.1.partial_cmp(&b.1).unwrap_or(Ordering::Equal))
        .map(|(i, _)| i)
}

fn astar(grid: &Grid, s: usize, g: usize) -> Option<Vec<usize>> {
    let n = grid.nx * grid.ny;
    let mut cost = vec![f64::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    let goal = grid.center(g);
    cost[s] = 0.0;
    heap.push(Open {
        f: grid.center(s).dist(goal),
        cell: s,
    });
    while let Some(Open { cell, f }) = heap.pop() {
        if cell == g {
            let mut out = vec![g];
            let mut c = g;
            while c != s {
                c = parent[c];
                out.push(c);
            }
            out.reverse();
            return Some(out);
        }
        if f > cost[cell] + grid.center(cell).dist(goal) + 1e-9 {
            continue;
        }
        let (ix, iy) = ((cell % grid.nx) as i64, (cell / grid.nx) as i64);
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                if dx == 0 && dy == 0 {
                    continue;
                }
                let (jx, jy) = (ix + dx, iy + dy);
                if jx < 0 || jy < 0 || jx >= grid.nx as i64 || jy >= grid.ny as i64 {
                    continue;
                }
                let nb = jy as usize * grid.nx + jx as usize;
                if !grid.free[nb] {
                    continue;
                }
                // No corner cutting on diagonals.
                if dx != 0 && dy != 0 {
                    let a = iy as usize * grid.nx + jx as usize;
                    let b = jy as usize * grid.nx + ix as usize;
                    if !grid.free[a] || !grid.free[b] {
                        continue;
                    }
                }
                let step = if dx != 0 && dy != 0 {
                    EE_GRID_PX * std::f64::consts::SQRT_2
                } else {
                    EE_GRID_PX
                };
                let c = cost[cell] + step;
                if c < cost[nb] {
                    cost[nb] = c;
                    parent[nb] = cell;
                    heap.push(Open {
                        f: c + grid.center(nb).dist(goal),
                        cell: nb,
                    });
                }
            }
        }
    }
    None
}

/// Greedy shortcutting: from each kept point jump to the farthest later point whose segment
/// keeps the clearance (or to the next point when none does).
fn shortcut(scene: &Scene, pts: &[Point], clearance_px: f64) -> Vec<Point> {
    let mut out = vec![pts[0]];
    let mut i = 0;
    while i + 1 < pts.len() {
        let mut next = i + 1;
        for j in (i + 2..pts.len()).rev() {
            if scene.segment_free(&Segment::new(pts[i], pts[j]), clearance_px) {
                next = j;
                break;
            }
        }
        out.push(pts[next]);
        i = next;
    }
    out
}

/// Follows σ_EE for one arm by carrot chasing.
#[derive(Clone, Debug, PartialEq)]
pub struct EePathTracker {
    path: Path,
    tau: f64,
}

impl EePathTracker {
    /// Starts at the beginning of `path`.
    pub fn new(path: Path) -> EePathTracker {
        EePathTracker { path, tau: 0.0 }
    }

    /// σ_EE.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether `r` is within [`EE_PATH_REACHED_PX`] of the end of σ_EE.
    pub fn reached(&self, r: Point) -> bool {
        r.dist(self.path.end()) <= EE_PATH_REACHED_PX
    }

    /// ṙ toward the carrot [`EE_LOOKAHEAD_PX`] ahead of `r`'s projection (progress never goes
    /// back), px/s, at [`EE_PATH_GAIN`] × distance.
    pub fn velocity(&mut self, r: Point) -> Point {
        let len = self.path.length();
        if len <= 0.0 {
            return (self.path.end() - r) * EE_PATH_GAIN;
        }
        let (t, _, _) = self.path.project_window(r, self.tau, 1.0);
        self.tau = self.tau.max(t);
        let carrot = self.path.point_at(self.tau + EE_LOOKAHEAD_PX / len);
        (carrot - r) * EE_PATH_GAIN
    }

    /// The time allowed to follow this path, s.
    pub fn time_budget_s(&self) -> f64 {
        EE_PATH_TIME_FACTOR * self.path.length() / (EE_LOOKAHEAD_PX * EE_PATH_GAIN)
            + EE_PATH_TIME_SLACK_S
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::{Obstacle, Polygon};

    fn wall_scene() -> Scene {
        Scene::new(
            400.0,
            300.0,
            vec![Obstacle {
                name: "wall".into(),
                polygon: Polygon::rect(Point::new(180.0, 60.0), Point::new(40.0, 180.0)),
            }],
        )
    }

    #[test]
    fn plans_around_a_wall_with_clearance() {
        let scene = wall_scene();
        let p = plan_ee_path(
            &scene,
            Point::new(100.0, 150.0),
            Point::new(300.0, 150.0),
            10.0,
        )
        .unwrap();
        assert_eq!(p.start(), Point::new(100.0, 150.0));
        assert_eq!(p.end(), Point::new(300.0, 150.0));
        for seg in p.segments() {
            assert!(scene.segment_clearance(&seg) >= 10.0 - 1e-6, "{seg:?}");
        }
        assert!(p.length() < 2.0 * 330.0);
    }

    #[test]
    fn an_end_effector_inside_the_band_climbs_out_and_goes_around() {
        // 4 px from the wall's left face, inside the 10 px band: every neighbour of the
        // start cell is closer than 10 px, so without the escape cells there is no path
        let scene = wall_scene();
        let start = Point::new(176.0, 150.0);
        let start_clr = scene.clearance(start).0;
        assert!(start_clr < 10.0, "{start_clr}");
        let p = plan_ee_path(&scene, start, Point::new(300.0, 150.0), 10.0).unwrap();
        assert_eq!(p.start(), start);
        // never deeper into the band than the start (less half a grid cell)
        for q in p.points() {
            assert!(
                scene.clearance(*q).0 >= start_clr - 0.5 * EE_GRID_PX,
                "{q:?}"
            );
        }
        // and at full clearance once it is out
        let far: Vec<&Point> = p
            .points()
            .iter()
            .filter(|q| q.dist(start) > 10.0 + 2.0 * EE_GRID_PX)
            .collect();
        assert!(!far.is_empty());
        for q in far {
            assert!(scene.clearance(*q).0 >= 10.0, "{q:?}");
        }
    }

    #[test]
    fn goal_inside_obstacle_moves_to_nearest_free_cell() {
        let scene = wall_scene();
        let p = plan_ee_path(
            &scene,
            Point::new(100.0, 150.0),
            Point::new(195.0, 150.0),
            10.0,
        )
        .unwrap();
        assert!(scene.clearance(p.end()).0 >= 10.0);
        assert!(
            p.end().dist(Point::new(170.0, 150.0)) < 2.0 * EE_GRID_PX,
            "{:?}",
            p.points()
        );
    }

    #[test]
    fn tracker_reaches_the_end() {
        let path = Path::new(vec![
            Point::new(0.0, 0.0),
            Point::new(50.0, 0.0),
            Point::new(50.0, 50.0),
        ])
        .unwrap();
        let mut t = EePathTracker::new(path);
        let mut r = Point::new(0.0, 0.0);
        for _ in 0..200 {
            r += t.velocity(r) * 0.04;
        }
        assert!(t.reached(r), "{r:?}");
    }
}
