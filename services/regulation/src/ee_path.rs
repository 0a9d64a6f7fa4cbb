//! Local end-effector paths σ_EE (§V-C): planning around obstacles on a small grid with A*
//! and shortcutting, and tracking by carrot following.
//!
//! # The object goes along
//!
//! The paper plans σ_EE for the end-effector alone and relaxes the object's constraints while
//! it is tracked. But the end-effector drags the object: a σ_EE that grazes an obstacle with
//! the end-effector drags a sheet hanging below it straight into that obstacle's face, where
//! the sheet jams and the arm stalls at its pull limit. So σ_EE's
//! cost also counts the object: its observed silhouette, carried rigidly with the
//! end-effector (a first-order guess of where it goes), and the mean shortfall of its points
//! from c₁'s clearance ([`Carried::deficit`]). A step costs its length × (1 +
//! [`EE_CARRY_WEIGHT`] × deficit): the path detours to carry the object clear where a detour
//! exists (over the obstacle rather than along its top) and accepts contact where none does
//! (contact stays allowed while σ_EE is tracked, as in the paper). The end-effector's own
//! clearance stays a hard constraint. Shortcutting keeps a shortcut only when it costs no
//! more than the path it replaces, so the detour is not cut away again.

use crate::error::RegulationError;
use dom_proto::{Path, Point, Scene, Segment};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Spacing of the τ-aligned point pairs of [`same_side`], px of the longer path.
pub const SAME_SIDE_STEP_PX: f64 = 4.0;

/// Whether paths `a` and `b` pass every obstacle on the same side: the
/// straight segments between their points at equal fractions of their lengths, every
/// [`SAME_SIDE_STEP_PX`] along the longer one, touch no obstacle or wall. Two paths round an
/// obstacle on opposite sides have a pair whose segment crosses it.
pub fn same_side(scene: &Scene, a: &Path, b: &Path) -> bool {
    let n = (a.length().max(b.length()) / SAME_SIDE_STEP_PX)
        .ceil()
        .max(1.0) as usize;
    (0..=n).all(|k| {
        let t = k as f64 / n as f64;
        let (p, q) = (a.point_at(t), b.point_at(t));
        p == q || scene.segment_free(&Segment::new(p, q), 0.0)
    })
}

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

/// σ_EE is given up as stalled when the end-effectors' progress along it (summed over the
/// arms) grows by less than [`EE_STALL_PX`] in this long, s. At the cruise speed
/// (30 px/s) the arms cover 90 px in that time; the time budget of a long σ_EE is tens of
/// seconds, which a caught object would otherwise spend holding the arms in place
/// (squeeze-sheet: 39 s, to the end of the run).
pub const EE_STALL_S: f64 = 3.0;

/// Progress along σ_EE below this within [`EE_STALL_S`] is a stall, px.
pub const EE_STALL_PX: f64 = 5.0;

/// Weight of the carried object's clearance deficit in σ_EE's cost ([`Carried::deficit`]):
/// a step along which every carried point is on an obstacle's boundary costs 1 + this times
/// its length. 8: a detour of up to 8× the length of a step that drags the whole object
/// along an obstacle is worth it.
pub const EE_CARRY_WEIGHT: f64 = 8.0;

/// At most this many silhouette points are carried (the contour evenly subsampled): the
/// deficit is a mean, and 32 points resolve it to about 3 %.
pub const EE_CARRY_MAX_POINTS: usize = 32;

/// A carried point deeper inside an obstacle than this many clearances counts as this deep
/// (the deficit of one point is at most 1 + this): a point cannot be pulled in further
/// than the object's own size, and one deep point must not outweigh the rest.
pub const EE_CARRY_MAX_DEPTH: f64 = 2.0;

/// The object σ_EE drags along: its silhouette as offsets from the end-effector, and the
/// clearance its points should keep (c₁'s threshold), px.
#[derive(Clone, Debug, PartialEq)]
pub struct Carried {
    offsets: Vec<Point>,
    clearance_px: f64,
}

impl Carried {
    /// The part of the silhouette `contour` (image px) that an end-effector at `ee` carries,
    /// to keep `clearance_px`: with other grasping end-effectors at `others`, only the
    /// points nearer to `ee` than to any of them (each grasp drives the part of the object
    /// nearest to it; the other part goes with the other arm's σ_EE). At most
    /// [`EE_CARRY_MAX_POINTS`] points, evenly spaced. `None` when there is nothing to carry:
    /// no such point, a non-finite point, or a clearance that is not positive.
    pub fn new(
        contour: &[Point],
        ee: Point,
        others: &[Point],
        clearance_px: f64,
    ) -> Option<Carried> {
        if !(ee.is_finite() && clearance_px.is_finite() && clearance_px > 0.0)
            || contour.iter().chain(others).any(|p| !p.is_finite())
        {
            return None;
        }
        let own: Vec<Point> = contour
            .iter()
            .copied()
            .filter(|p| others.iter().all(|o| p.dist_sq(ee) <= p.dist_sq(*o)))
            .collect();
        if own.is_empty() {
            return None;
        }
        let n = own.len().min(EE_CARRY_MAX_POINTS);
        let offsets = (0..n).map(|i| own[i * own.len() / n] - ee).collect();
        Some(Carried {
            offsets,
            clearance_px,
        })
    }

    /// The mean clearance shortfall of the silhouette carried to an end-effector at `at`, in
    /// clearances: 0 when every point keeps the clearance, 1 when every point is on an
    /// obstacle's boundary, more when points are inside one (each counted at most
    /// [`EE_CARRY_MAX_DEPTH`] clearances deep). The image border counts as an obstacle.
    pub fn deficit(&self, scene: &Scene, at: Point) -> f64 {
        let c = self.clearance_px;
        let total: f64 = self
            .offsets
            .iter()
            .map(|&o| {
                let d = scene.signed_clearance(at + o).0;
                ((c - d) / c).clamp(0.0, 1.0 + EE_CARRY_MAX_DEPTH)
            })
            .sum();
        total / self.offsets.len() as f64
    }
}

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
    plan_ee_path_carrying(scene, start, goal, clearance_px, None)
}

/// [`plan_ee_path`] for an end-effector that drags `carried` along: the A* cost and the
/// shortcutting also count the object's clearance deficit (module docs). With `None` it is
/// [`plan_ee_path`]. Fails as that does.
pub fn plan_ee_path_carrying(
    scene: &Scene,
    start: Point,
    goal: Point,
    clearance_px: f64,
    carried: Option<&Carried>,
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
    let mut cost = StepCost::new(scene, &grid, carried);
    let cells = astar(&grid, s, g, &mut cost)
        .ok_or_else(|| RegulationError::EePath("no collision-free path in the window".into()))?;
    let mut pts = vec![start];
    pts.extend(cells.iter().skip(1).map(|&c| grid.center(c)));
    if cells.len() > 1 {
        pts.pop();
    }
    pts.push(goal_pt);
    let pts = shortcut(scene, &grid, &pts, clearance_px, &mut cost);
    Path::new(pts).map_err(|e| RegulationError::EePath(e.to_string()))
}

/// The cost of moving the end-effector: length × (1 + [`EE_CARRY_WEIGHT`] × the carried
/// object's deficit), the deficit evaluated once per grid cell, when first needed.
struct StepCost<'a> {
    scene: &'a Scene,
    carried: Option<&'a Carried>,
    /// Deficit per cell; NaN until evaluated.
    deficit: Vec<f64>,
}

impl<'a> StepCost<'a> {
    fn new(scene: &'a Scene, grid: &Grid, carried: Option<&'a Carried>) -> StepCost<'a> {
        let n = if carried.is_some() {
            grid.nx * grid.ny
        } else {
            0
        };
        StepCost {
            scene,
            carried,
            deficit: vec![f64::NAN; n],
        }
    }

    /// The cost factor (≥ 1) in cell `c`.
    fn factor(&mut self, grid: &Grid, c: usize) -> f64 {
        let Some(carried) = self.carried else {
            return 1.0;
        };
        if self.deficit[c].is_nan() {
            self.deficit[c] = carried.deficit(self.scene, grid.center(c));
        }
        1.0 + EE_CARRY_WEIGHT * self.deficit[c]
    }

    /// The cost of the straight move from `a` to `b`, sampled every half cell.
    fn segment(&mut self, grid: &Grid, a: Point, b: Point) -> f64 {
        let len = a.dist(b);
        if self.carried.is_none() {
            return len;
        }
        let n = (len / (0.5 * EE_GRID_PX)).ceil().max(1.0) as usize;
        let step = len / n as f64;
        (0..n)
            .map(|i| {
                let mid = a + (b - a) * ((i as f64 + 0.5) / n as f64);
                step * self.factor(grid, grid.cell_of(mid))
            })
            .sum()
    }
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

fn astar(grid: &Grid, s: usize, g: usize, cost_of: &mut StepCost) -> Option<Vec<usize>> {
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
                // the mean of both cells' factors: the move spends half its length in each
                let factor = 0.5 * (cost_of.factor(grid, cell) + cost_of.factor(grid, nb));
                let c = cost[cell] + step * factor;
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
/// keeps the clearance and costs no more than the path it replaces (or to the next point
/// when none does).
fn shortcut(
    scene: &Scene,
    grid: &Grid,
    pts: &[Point],
    clearance_px: f64,
    cost: &mut StepCost,
) -> Vec<Point> {
    // cost along the path up to each point
    let mut along = vec![0.0; pts.len()];
    for k in 1..pts.len() {
        along[k] = along[k - 1] + cost.segment(grid, pts[k - 1], pts[k]);
    }
    let mut out = vec![pts[0]];
    let mut i = 0;
    while i + 1 < pts.len() {
        let mut next = i + 1;
        for j in (i + 2..pts.len()).rev() {
            if scene.segment_free(&Segment::new(pts[i], pts[j]), clearance_px)
                && cost.segment(grid, pts[i], pts[j]) <= (along[j] - along[i]) * (1.0 + 1e-9)
            {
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

    /// How far along σ_EE the tracker has got (its projection never goes back), px.
    pub fn progress_px(&self) -> f64 {
        self.tau * self.path.length()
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
    fn paths_round_the_wall_on_opposite_sides_are_not_on_the_same_side() {
        // the wall spans x 180–220, y 60–240: over its top or under its bottom
        let scene = wall_scene();
        let pts = |v: &[(f64, f64)]| Path::new(v.iter().map(|&(x, y)| Point::new(x, y)).collect());
        let over = pts(&[(100.0, 150.0), (200.0, 40.0), (300.0, 150.0)]).unwrap();
        let under = pts(&[(100.0, 150.0), (200.0, 260.0), (300.0, 150.0)]).unwrap();
        let over_wider = pts(&[(100.0, 150.0), (200.0, 20.0), (300.0, 150.0)]).unwrap();
        assert!(!same_side(&scene, &over, &under));
        assert!(!same_side(&scene, &under, &over));
        assert!(same_side(&scene, &over, &over_wider));
        assert!(same_side(&scene, &under, &under));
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

    /// A sheet hanging below and behind the end-effector: its outline as image points for
    /// an end-effector at `ee` (60 px back, 50 px down).
    fn hanging_sheet(ee: Point) -> Vec<Point> {
        let mut c = Vec::new();
        for i in 0..=6 {
            c.push(ee + Point::new(-10.0 * i as f64, 0.0));
        }
        for i in 1..=5 {
            c.push(ee + Point::new(-60.0, 10.0 * i as f64));
        }
        for i in 1..=6 {
            c.push(ee + Point::new(-60.0 + 10.0 * i as f64, 50.0));
        }
        for i in 1..5 {
            c.push(ee + Point::new(0.0, 50.0 - 10.0 * i as f64));
        }
        c
    }

    #[test]
    fn the_carried_deficit_counts_points_short_of_the_clearance() {
        let scene = wall_scene();
        let ee = Point::new(100.0, 150.0);
        let sheet = hanging_sheet(ee);
        let c = Carried::new(&sheet, ee, &[], 15.0).unwrap();
        assert_eq!(
            c.deficit(&scene, ee),
            0.0,
            "clear of the wall and the border"
        );
        // carried so that its right edge lies on the wall's left face (x = 180)
        let on_face = c.deficit(&scene, Point::new(180.0, 150.0));
        assert!(on_face > 0.2 && on_face < 1.0, "{on_face}");
        // and pushed well into the wall: more
        assert!(c.deficit(&scene, Point::new(215.0, 150.0)) > on_face);
        assert!(Carried::new(&[], ee, &[], 15.0).is_none());
        assert!(Carried::new(&sheet, ee, &[], 0.0).is_none());
        assert!(Carried::new(&[Point::new(f64::NAN, 0.0)], ee, &[], 15.0).is_none());
        let many: Vec<Point> = (0..500)
            .map(|i| ee + Point::new(-0.1 * i as f64, 0.0))
            .collect();
        assert_eq!(
            Carried::new(&many, ee, &[], 15.0).unwrap().offsets.len(),
            EE_CARRY_MAX_POINTS
        );
        // a second grasp at the sheet's far corner takes the points nearer to it
        let other = ee + Point::new(-60.0, 50.0);
        let half = Carried::new(&sheet, ee, &[other], 15.0).unwrap();
        assert!(half.offsets.len() < sheet.len());
        for o in &half.offsets {
            assert!((ee + *o).dist(ee) <= (ee + *o).dist(other), "{o:?}");
        }
        // a grasp that holds nothing of it carries nothing
        assert!(Carried::new(&sheet, ee + Point::new(500.0, 0.0), &[ee], 15.0).is_none());
    }

    #[test]
    fn a_carried_sheet_is_lifted_over_a_wall_the_end_effector_alone_would_graze() {
        // a wall from y = 120 down to the border; the end-effector crosses 20 px above its
        // top, clear for itself, but the sheet hanging 50 px below it would be dragged
        // through the wall's top
        let scene = Scene::new(
            400.0,
            300.0,
            vec![Obstacle {
                name: "wall".into(),
                polygon: Polygon::rect(Point::new(180.0, 120.0), Point::new(40.0, 180.0)),
            }],
        );
        let (start, goal) = (Point::new(100.0, 100.0), Point::new(300.0, 100.0));
        let plain = plan_ee_path(&scene, start, goal, 10.0).unwrap();
        assert_eq!(
            plain.points().len(),
            2,
            "straight across: {:?}",
            plain.points()
        );

        let carried = Carried::new(&hanging_sheet(start), start, &[], 15.0).unwrap();
        let p = plan_ee_path_carrying(&scene, start, goal, 10.0, Some(&carried)).unwrap();
        assert_eq!((p.start(), p.end()), (start, goal));
        for seg in p.segments() {
            assert!(scene.segment_clearance(&seg) >= 10.0 - 1e-6, "{seg:?}");
        }
        // over the wall, the end-effector is high enough for the sheet to clear it
        let highest = p.points().iter().map(|q| q.y).fold(f64::INFINITY, f64::min);
        assert!(highest <= 60.0, "{:?}", p.points());
        // and the sheet's deficit integrated along the path is far smaller
        let dragged = |path: &Path| -> f64 {
            (0..=200)
                .map(|i| carried.deficit(&scene, path.point_at(i as f64 / 200.0)))
                .sum::<f64>()
        };
        let (lifted, grazed) = (dragged(&p), dragged(&plain));
        assert!(
            grazed > 5.0 && lifted < 0.2 * grazed,
            "{lifted} vs {grazed}"
        );
        // without a carried object the planner is the plain one
        let none = plan_ee_path_carrying(&scene, start, goal, 10.0, None).unwrap();
        assert_eq!(none.points(), plain.points());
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
