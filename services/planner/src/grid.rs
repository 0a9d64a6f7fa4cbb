//! A uniform grid over the image and the two cell walks the accelerators need: the cells a
//! segment passes through (for queries) and the cells a segment touches, exactly (for
//! registration).

use dom_proto::{Aabb, Point, Segment};

/// Margin (px) by which a cell is grown when deciding whether a registered segment touches
/// it. It absorbs the float round-off of the query walk, so that a point a query visits and
/// a point a registration covers agree to well below a pixel.
pub(crate) const CELL_MARGIN_PX: f64 = 1e-6;

/// A grid of square cells of side `cell` px covering `[0, width] × [0, height]`.
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    pub cell: f64,
    inv_cell: f64,
    pub nx: usize,
    pub ny: usize,
}

impl Grid {
    /// A grid for an image of `width × height` px with cells of side `cell` px (all positive
    /// and finite; the callers validate them).
    pub fn new(width: f64, height: f64, cell: f64) -> Grid {
        let nx = ((width / cell).ceil() as usize).max(1);
        let ny = ((height / cell).ceil() as usize).max(1);
        Grid {
            cell,
            inv_cell: 1.0 / cell,
            nx,
            ny,
        }
    }

    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    pub fn index(&self, ix: usize, iy: usize) -> usize {
        iy * self.nx + ix
    }

    /// The cell containing `p`, clamped to the grid (NaN goes to cell 0).
    #[inline]
    pub fn cell_of(&self, p: Point) -> (usize, usize) {
        (
            clamp_index(p.x * self.inv_cell, self.nx),
            clamp_index(p.y * self.inv_cell, self.ny),
        )
    }

    /// The closed box of cell `(ix, iy)`.
    pub fn cell_box(&self, ix: usize, iy: usize) -> Aabb {
        let min = Point::new(ix as f64 * self.cell, iy as f64 * self.cell);
        Aabb {
            min,
            max: min + Point::new(self.cell, self.cell),
        }
    }

    pub fn cell_center(&self, ix: usize, iy: usize) -> Point {
        Point::new((ix as f64 + 0.5) * self.cell, (iy as f64 + 0.5) * self.cell)
    }

    /// Calls `f(cell index)` for every cell the segment passes through, from `s.a` to `s.b`
    /// (Amanatides–Woo traversal), stopping early when `f` returns `false`. Returns `false`
    /// if it was stopped. Both end points must lie in the grid's area (they are clamped).
    pub fn walk<F: FnMut(usize) -> bool>(&self, s: &Segment, mut f: F) -> bool {
        let (mut ix, mut iy) = self.cell_of(s.a);
        let (ex, ey) = self.cell_of(s.b);
        let d = s.b - s.a;
        let (step_x, mut t_max_x, t_delta_x) = axis_setup(s.a.x, d.x, ix, self.cell);
        let (step_y, mut t_max_y, t_delta_y) = axis_setup(s.a.y, d.y, iy, self.cell);
        // The exact walk needs |ex-ix| + |ey-iy| steps; the bound only guards against float
        // drift looping forever.
        let max_steps = ex.abs_diff(ix) + ey.abs_diff(iy) + 2;
        for _ in 0..max_steps {
            if !f(self.index(ix, iy)) {
                return false;
            }
            if ix == ex && iy == ey {
                return true;
            }
            if t_max_x < t_max_y {
                if (step_x < 0 && ix == 0) || (step_x > 0 && ix + 1 >= self.nx) || step_x == 0 {
                    break;
                }
                ix = (ix as isize + step_x) as usize;
                t_max_x += t_delta_x;
            } else {
                if (step_y < 0 && iy == 0) || (step_y > 0 && iy + 1 >= self.ny) || step_y == 0 {
                    break;
                }
                iy = (iy as isize + step_y) as usize;
                t_max_y += t_delta_y;
            }
        }
        // Float drift left the walk before the end cell: visit it too, so that both end
        // points are always covered.
        f(self.index(ex, ey))
    }

    /// Calls `f(cell index)` for every cell whose box, grown by [`CELL_MARGIN_PX`], the
    /// segment touches. Used to register passage segments.
    pub fn for_each_touching<F: FnMut(usize)>(&self, s: &Segment, mut f: F) {
        let bb = s.aabb().inflated(CELL_MARGIN_PX);
        let (x0, y0) = self.cell_of(bb.min);
        let (x1, y1) = self.cell_of(bb.max);
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                if segment_touches_box(s, &self.cell_box(ix, iy).inflated(CELL_MARGIN_PX)) {
                    f(self.index(ix, iy));
                }
            }
        }
    }
}

/// `floor(f)` clamped to `[0, n)`; truncation equals floor for f ≥ 0 and negatives clamp to 0.
#[inline]
fn clamp_index(f: f64, n: usize) -> usize {
    if f >= 1.0 {
        // through u32: a float→u32 cast is a few instructions, a float→usize one many more
        // on x86-64; grids never have 2³² cells along an axis
        (f as u32 as usize).min(n - 1)
    } else {
        0
    }
}

fn axis_setup(origin: f64, d: f64, i: usize, cell: f64) -> (isize, f64, f64) {
    // one division per axis: divisions are the slow part of the setup
    if d > 0.0 {
        let inv = 1.0 / d;
        let next = (i as f64 + 1.0) * cell;
        (1, (next - origin) * inv, cell * inv)
    } else if d < 0.0 {
        let inv = 1.0 / d;
        let next = i as f64 * cell;
        (-1, (next - origin) * inv, -cell * inv)
    } else {
        (0, f64::INFINITY, f64::INFINITY)
    }
}

/// Whether the closed segment meets the closed box (Liang–Barsky clipping).
pub(crate) fn segment_touches_box(s: &Segment, b: &Aabb) -> bool {
    let d = s.b - s.a;
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-d.x, s.a.x - b.min.x),
        (d.x, b.max.x - s.a.x),
        (-d.y, s.a.y - b.min.y),
        (d.y, b.max.y - s.a.y),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }

    #[test]
    fn walk_visits_the_cells_of_a_diagonal() {
        let g = Grid::new(40.0, 40.0, 10.0);
        let mut cells = Vec::new();
        g.walk(&Segment::new(p(1.0, 1.0), p(25.0, 15.0)), |c| {
            cells.push(c);
            true
        });
        // start cell (0,0), end cell (2,1)
        assert_eq!(cells.first(), Some(&g.index(0, 0)));
        assert_eq!(cells.last(), Some(&g.index(2, 1)));
        // every point sampled along the segment is in a visited cell
        for k in 0..=100 {
            let q = p(1.0, 1.0).lerp(p(25.0, 15.0), k as f64 / 100.0);
            let (ix, iy) = g.cell_of(q);
            assert!(cells.contains(&g.index(ix, iy)), "point {q:?} missed");
        }
    }

    #[test]
    fn walk_can_stop_early() {
        let g = Grid::new(40.0, 40.0, 10.0);
        let mut n = 0;
        let done = g.walk(&Segment::new(p(1.0, 5.0), p(39.0, 5.0)), |_| {
            n += 1;
            n < 2
        });
        assert!(!done);
        assert_eq!(n, 2);
    }

    #[test]
    fn touching_cells_are_exact() {
        let g = Grid::new(40.0, 40.0, 10.0);
        let mut cells = Vec::new();
        g.for_each_touching(&Segment::new(p(1.0, 1.0), p(39.0, 39.0)), |c| cells.push(c));
        // the diagonal touches the diagonal cells and, at the corners, their neighbours
        for i in 0..4 {
            assert!(cells.contains(&g.index(i, i)));
        }
        assert!(!cells.contains(&g.index(3, 0)));
        assert!(!cells.contains(&g.index(0, 3)));
    }

    #[test]
    fn box_clipping() {
        let b = Aabb {
            min: p(0.0, 0.0),
            max: p(10.0, 10.0),
        };
        assert!(segment_touches_box(
            &Segment::new(p(-5.0, 5.0), p(15.0, 5.0)),
            &b
        ));
        assert!(segment_touches_box(
            &Segment::new(p(2.0, 2.0), p(3.0, 3.0)),
            &b
        ));
        assert!(!segment_touches_box(
            &Segment::new(p(-5.0, 11.0), p(15.0, 11.0)),
            &b
        ));
        assert!(!segment_touches_box(
            &Segment::new(p(11.0, -5.0), p(20.0, 5.0)),
            &b
        ));
        assert!(segment_touches_box(
            &Segment::new(p(10.0, -5.0), p(10.0, 0.0)),
            &b
        ));
    }
}
