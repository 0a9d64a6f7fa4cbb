//! The spatial index of RRT* tree nodes: a uniform grid of buckets over the image, answering
//! the three queries of Algorithm 1 exactly — Nearest, k-nearest and fixed-radius Near.
//!
//! The tree lives in a bounded image and its nodes fill it roughly uniformly, so a grid
//! sized for a few nodes per cell ([`NODES_PER_CELL`]) answers a query by scanning a handful
//! of cells around the query point, without the recursion and heap of a kd-tree, and with
//! no allocation per query (results go into a caller-owned buffer). Every query is clipped
//! to the bounding box of the occupied cells:
//!
//! * **Nearest** scans square rings of cells around the query cell until the ring's distance
//!   bound exceeds the best distance found, so a query far from a young, compact tree skips
//!   the empty image between them;
//! * **within** (radius Near) scans, row by row, the cells that meet the disc;
//! * **k-nearest** is a disc scan with a radius guessed from the node density (grown when it
//!   holds fewer than k nodes), then an exact selection of the k least: a radix step over
//!   distance bins, then a select inside the one bin that holds the k-th.
//!
//! Ties are broken by node index: the nearest node, and the k nearest nodes, are the least in
//! the order (squared distance, index), so answers do not depend on the scan order.
//!
//! Storage: each row of cells keeps its nodes in flat (x, y) and index arrays, sorted by
//! cell (and by insertion within a cell), with the start of every cell's run. The cells of a
//! row that a query scans are then one contiguous run of nodes, read without a per-cell loop
//! and accepted without a branch per node. An insertion shifts the rest of its row (a few
//! kilobytes at most on the benchmark scenes).

use dom_proto::Point;

/// Target mean number of nodes per cell when the tree holds its expected node count: the
/// cell side is `(image area · NODES_PER_CELL / expected nodes)^{1/2}`. Chosen on the
/// benchmark scenes (`dom bench plan`, instruction counts of whole plans): fewer nodes per
/// cell mean more rows per disc scan, more mean longer row shifts per insertion and more
/// nodes per Nearest cell.
pub const NODES_PER_CELL: f64 = 8.0;

/// Smallest cell side, px.
pub const MIN_CELL_PX: f64 = 1.0;

/// Most cells of a grid (bounds the memory for tiny cells on huge images).
pub const MAX_CELLS: usize = 1 << 20;

/// Relative (and absolute, px) growth of the box [`NodeGrid::nearest`] searches around a node
/// found in the query's cell, so that round-off never leaves out a node that ties with it.
const NEAREST_BOX_SLACK: f64 = 1e-9;

/// Relative shrink of the ring distance bounds, so that float round-off of a squared
/// distance never lets a query stop before a node that ties or beats its answer.
const RING_BOUND_SHRINK: f64 = 1e-9;

/// One stored node: its position and index.
#[derive(Clone, Copy, Debug)]
struct Entry {
    x: f64,
    y: f64,
    item: u32,
}

/// A neighbour found by a query: node index and squared distance to the query point, px².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// The node index given to [`NodeGrid::add`].
    pub item: u32,
    /// Squared distance to the query point, px².
    pub dist_sq: f64,
}

impl Neighbour {
    /// The (squared distance, index) order that breaks ties by index.
    fn key_cmp(&self, other: &Neighbour) -> std::cmp::Ordering {
        self.dist_sq
            .total_cmp(&other.dist_sq)
            .then(self.item.cmp(&other.item))
    }
}

/// Row runs a disc scan collects before reading their nodes.
const SCAN_RUNS: usize = 32;

/// The filler of result slots not yet written.
const NO_NEIGHBOUR: Neighbour = Neighbour {
    item: u32::MAX,
    dist_sq: f64::NAN,
};

/// One row of cells: its nodes sorted by cell, insertion order within a cell; cell `ix` holds
/// `starts[ix]..starts[ix + 1]`.
#[derive(Clone, Debug)]
struct Row {
    /// Coordinates (x, y), px.
    xys: Vec<[f64; 2]>,
    items: Vec<u32>,
    starts: Vec<u32>,
}

/// Inclusive cell-index box of the occupied cells.
#[derive(Clone, Copy, Debug)]
struct CellBox {
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
}

/// A uniform grid of node buckets over `[0, width] × [0, height]` (see the module docs).
/// Points and query points must lie in that area (the planner only stores and queries
/// points of the image).
#[derive(Clone, Debug)]
pub struct NodeGrid {
    cell: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    rows: Vec<Row>,
    occupied: Option<CellBox>,
    len: usize,
    free_area: f64,
    /// Running mean of the k-th neighbour distance over its uniform estimate: a speed hint
    /// for the next k-nearest guess (answers never depend on it).
    knn_ratio: std::cell::Cell<f64>,
}

impl NodeGrid {
    /// An empty grid for an image of `width × height` px (positive, finite) that is expected
    /// to hold about `expected` nodes, spread over at most `free_area` px² of it (the
    /// k-nearest radius guess, [`NodeGrid::k_nearest`]; any value is correct, a close one is
    /// fastest).
    pub fn new(width: f64, height: f64, expected: usize, free_area: f64) -> NodeGrid {
        let area = (width * height).max(1.0);
        let mut cell = (area * NODES_PER_CELL / expected.max(1) as f64)
            .sqrt()
            .max(MIN_CELL_PX);
        let count = |c: f64| {
            (((width / c).ceil() as usize).max(1))
                .saturating_mul(((height / c).ceil() as usize).max(1))
        };
        while count(cell) > MAX_CELLS {
            cell *= 2.0;
        }
        let nx = ((width / cell).ceil() as usize).max(1);
        let ny = ((height / cell).ceil() as usize).max(1);
        NodeGrid {
            cell,
            inv_cell: 1.0 / cell,
            nx,
            ny,
            rows: (0..ny)
                .map(|_| Row {
                    xys: Vec::new(),
                    items: Vec::new(),
                    starts: vec![0; nx + 1],
                })
                .collect(),
            occupied: None,
            len: 0,
            free_area: if free_area > 0.0 { free_area } else { area },
            knn_ratio: std::cell::Cell::new(1.0),
        }
    }

    /// Number of stored nodes.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no node is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The cell side, px.
    pub fn cell_px(&self) -> f64 {
        self.cell
    }

    fn cell_of(&self, p: Point) -> (usize, usize) {
        (
            clamp_index(p.x * self.inv_cell, self.nx),
            clamp_index(p.y * self.inv_cell, self.ny),
        )
    }

    /// Stores node `item` at `p`.
    pub fn add(&mut self, p: Point, item: u32) {
        let (ix, iy) = self.cell_of(p);
        let row = &mut self.rows[iy];
        // at the end of the cell's run: runs keep insertion order
        let at = row.starts[ix + 1] as usize;
        row.xys.insert(at, [p.x, p.y]);
        row.items.insert(at, item);
        for s in &mut row.starts[ix + 1..] {
            *s += 1;
        }
        self.len += 1;
        self.occupied = Some(match self.occupied {
            None => CellBox {
                x0: ix,
                x1: ix,
                y0: iy,
                y1: iy,
            },
            Some(b) => CellBox {
                x0: b.x0.min(ix),
                x1: b.x1.max(ix),
                y0: b.y0.min(iy),
                y1: b.y1.max(iy),
            },
        });
    }

    /// Calls `f` on every entry of cells `xa..=xb` of row `iy`, in scan order.
    #[inline]
    fn for_run<F: FnMut(&Entry)>(&self, iy: usize, xa: usize, xb: usize, f: &mut F) {
        let row = &self.rows[iy];
        let (lo, hi) = (row.starts[xa] as usize, row.starts[xb + 1] as usize);
        for (&[x, y], &item) in row.xys[lo..hi].iter().zip(&row.items[lo..hi]) {
            f(&Entry { x, y, item });
        }
    }

    /// Calls `f` on every entry of the cells of ring `r` around cell `(cx, cy)` (the cells at
    /// Chebyshev cell distance exactly `r`) that lie in the occupied box `b`.
    fn for_ring<F: FnMut(&Entry)>(&self, cx: usize, cy: usize, r: usize, b: CellBox, mut f: F) {
        let (cx, cy, ri) = (cx as isize, cy as isize, r as isize);
        let (bx0, bx1, by0, by1) = (b.x0 as isize, b.x1 as isize, b.y0 as isize, b.y1 as isize);
        let row = |iy: isize, xa: isize, xb: isize, f: &mut F| {
            if iy < by0 || iy > by1 {
                return;
            }
            let (xa, xb) = (xa.max(bx0), xb.min(bx1));
            if xa <= xb {
                self.for_run(iy as usize, xa as usize, xb as usize, f);
            }
        };
        row(cy - ri, cx - ri, cx + ri, &mut f);
        if r == 0 {
            return;
        }
        row(cy + ri, cx - ri, cx + ri, &mut f);
        for ix in [cx - ri, cx + ri] {
            if ix < bx0 || ix > bx1 {
                continue;
            }
            for iy in (cy - ri + 1).max(by0)..=(cy + ri - 1).min(by1) {
                self.for_run(iy as usize, ix as usize, ix as usize, &mut f);
            }
        }
    }

    /// The first ring around `(cx, cy)` that meets `b`.
    fn first_ring(cx: usize, cy: usize, b: CellBox) -> usize {
        (b.x0.saturating_sub(cx))
            .max(cx.saturating_sub(b.x1))
            .max(b.y0.saturating_sub(cy))
            .max(cy.saturating_sub(b.y1))
    }

    /// Whether rings up to `r` around `(cx, cy)` cover `b`.
    fn ring_covers(cx: usize, cy: usize, r: usize, b: CellBox) -> bool {
        cx.saturating_sub(r) <= b.x0
            && cx + r >= b.x1
            && cy.saturating_sub(r) <= b.y0
            && cy + r >= b.y1
    }

    /// The nearest node to `q` (ties: the least index), or `None` when the grid is empty (or
    /// `q` is not finite).
    pub fn nearest(&self, q: Point) -> Option<Neighbour> {
        let b = self.occupied?;
        let (cx, cy) = self.cell_of(q);
        let best = std::cell::Cell::new(Neighbour {
            item: u32::MAX,
            dist_sq: f64::INFINITY,
        });
        let mut update = |e: &Entry| {
            let n = Neighbour {
                item: e.item,
                dist_sq: dist_sq(q, e),
            };
            if n.key_cmp(&best.get()).is_lt() {
                best.set(n);
            }
        };
        if (b.x0..=b.x1).contains(&cx) && (b.y0..=b.y1).contains(&cy) {
            // q's own cell first; a node there bounds the search to the cells that meet the
            // box of that radius (usually q's cell and a neighbour or two), and a node that
            // beats it lies in one of them
            self.for_run(cy, cx, cx, &mut update);
            if best.get().item != u32::MAX {
                let r = best.get().dist_sq.sqrt() * (1.0 + NEAREST_BOX_SLACK) + NEAREST_BOX_SLACK;
                let (x0, y0) = self.cell_of(Point::new(q.x - r, q.y - r));
                let (x1, y1) = self.cell_of(Point::new(q.x + r, q.y + r));
                let (x0, x1) = (x0.max(b.x0), x1.min(b.x1));
                for iy in y0.max(b.y0)..=y1.min(b.y1) {
                    // q's cell is read again: its nodes tie or lose, and keys are unique
                    self.for_run(iy, x0, x1, &mut update);
                }
                return Some(best.get());
            }
        }
        let mut r = Self::first_ring(cx, cy, b);
        loop {
            // every entry of ring r or beyond is farther than (r − 1) · cell from q
            if r >= 1 {
                let bound = (r - 1) as f64 * self.cell * (1.0 - RING_BOUND_SHRINK);
                if best.get().dist_sq < bound * bound {
                    break;
                }
            }
            self.for_ring(cx, cy, r, b, &mut update);
            if Self::ring_covers(cx, cy, r, b) {
                break;
            }
            r += 1;
        }
        // a query that is not a finite point compares no distance
        let best = best.get();
        (best.item != u32::MAX).then_some(best)
    }

    /// Every node within `radius` px of `q` (closed disc) into `out` (cleared first), in scan
    /// order.
    pub fn within(&self, q: Point, radius: f64, out: &mut Vec<Neighbour>) {
        out.clear();
        self.scan_disc(q, radius, out);
    }

    /// Appends every node within `radius` px of `q` (closed disc) to `out`, in scan order
    /// (rows up, cells left to right, each cell's nodes in insertion order).
    #[inline]
    fn scan_disc(&self, q: Point, radius: f64, out: &mut Vec<Neighbour>) {
        let Some(b) = self.occupied else {
            return;
        };
        let r2 = radius * radius;
        let (x0, y0) = self.cell_of(Point::new(q.x - radius, q.y - radius));
        let (x1, y1) = self.cell_of(Point::new(q.x + radius, q.y + radius));
        let (qx, _) = self.cell_of(q);
        let (x0, x1) = (x0.max(b.x0), x1.min(b.x1));
        if x0 > x1 {
            return;
        }
        // a cell is dropped from a row's ends only when it is farther than the disc by this
        // margin (round-off), px²
        let slack = ROW_SLACK_REL * (1.0 + r2);
        // the rows' runs first (row, start, end), then their nodes in one go
        let mut runs = [(0u32, 0u32, 0u32); SCAN_RUNS];
        let mut nr = 0usize;
        let mut total = 0usize;
        let (ya, yb) = (y0.max(b.y0), y1.min(b.y1));
        for iy in ya..=yb {
            // the row's cells that meet the disc: trim the bounding square's ends while a
            // cell lies wholly beyond |dx|² ≤ r² − dy², dy the distance from q to the band
            // (no square root: at most a cell or two go)
            let band0 = iy as f64 * self.cell;
            let dy = (band0 - q.y).max(q.y - (band0 + self.cell)).max(0.0);
            let rem = r2 - dy * dy + slack;
            if rem < 0.0 {
                continue;
            }
            let (mut xa, mut xb) = (x0, x1);
            while xa < qx && xa < xb {
                let dx = q.x - (xa + 1) as f64 * self.cell;
                if dx > 0.0 && dx * dx > rem {
                    xa += 1;
                } else {
                    break;
                }
            }
            while xb > qx && xb > xa {
                let dx = xb as f64 * self.cell - q.x;
                if dx > 0.0 && dx * dx > rem {
                    xb -= 1;
                } else {
                    break;
                }
            }
            let row = &self.rows[iy];
            let (lo, hi) = (row.starts[xa], row.starts[xb + 1]);
            if lo == hi {
                continue;
            }
            runs[nr] = (iy as u32, lo, hi);
            nr += 1;
            total += (hi - lo) as usize;
            if nr == SCAN_RUNS || iy == yb {
                self.accept_runs(q, r2, &runs[..nr], total, out);
                nr = 0;
                total = 0;
            }
        }
        if nr > 0 {
            self.accept_runs(q, r2, &runs[..nr], total, out);
        }
    }

    /// Appends the nodes of `runs` (row, start, end; `total` nodes) within `r2` px² of `q`
    /// to `out`, in order, without a branch per node: every candidate is written, and the
    /// next one overwrites it unless it was inside the disc.
    #[inline]
    fn accept_runs(
        &self,
        q: Point,
        r2: f64,
        runs: &[(u32, u32, u32)],
        total: usize,
        out: &mut Vec<Neighbour>,
    ) {
        let n0 = out.len();
        out.resize(n0 + total, NO_NEIGHBOUR);
        let dst = &mut out[n0..];
        let mut m = 0usize;
        for &(iy, lo, hi) in runs {
            let row = &self.rows[iy as usize];
            let (lo, hi) = (lo as usize, hi as usize);
            for (&[x, y], &item) in row.xys[lo..hi].iter().zip(&row.items[lo..hi]) {
                let (dx, dy) = (x - q.x, y - q.y);
                let d2 = dx * dx + dy * dy;
                let ok = d2 <= r2;
                dst[m] = Neighbour { item, dist_sq: d2 };
                m += ok as usize;
            }
        }
        out.truncate(n0 + m);
    }

    /// The `k` nearest nodes to `q` no farther than `max_radius` px (fewer when fewer are
    /// that close) into `out` (cleared first), in scan order (the order [`NodeGrid::within`]
    /// lists them in, which does not depend on the radius a query needed). Ties at the k-th
    /// distance are broken by the least index.
    ///
    /// A fixed-radius query with a radius guessed from the node density (the k-th neighbour
    /// distance of uniformly spread nodes, scaled by the running ratio of the distances
    /// actually found, times [`KNN_GUESS_MARGIN`]) usually holds k nodes
    /// already; otherwise the radius grows by [`KNN_GROWTH`] until it does or reaches
    /// `max_radius`. The k least of the candidates are then selected.
    pub fn k_nearest(&self, q: Point, k: usize, max_radius: f64, out: &mut Vec<Neighbour>) {
        out.clear();
        let Some(b) = self.occupied else {
            return;
        };
        if k == 0 || max_radius.is_nan() || max_radius < 0.0 {
            return;
        }
        // area per node: the free area, or the occupied cells of a young, compact tree
        let occupied_area = ((b.x1 - b.x0 + 1) * (b.y1 - b.y0 + 1)) as f64 * self.cell * self.cell;
        let per_node = occupied_area.min(self.free_area) / self.len as f64;
        let uniform = (k as f64 * per_node / std::f64::consts::PI).sqrt();
        let mut radius = (uniform * self.knn_ratio.get() * KNN_GUESS_MARGIN).min(max_radius);
        loop {
            out.clear();
            self.scan_disc(q, radius, out);
            if out.len() >= k || out.len() == self.len || radius >= max_radius {
                break;
            }
            // grow to where the density seen so far puts k nodes, by at least KNN_GROWTH
            let seen = out.len().max(1) as f64;
            let grow = ((k as f64 / seen).sqrt() * KNN_GUESS_MARGIN).max(KNN_GROWTH);
            radius = (radius * grow).min(max_radius);
        }
        if out.len() < k {
            return;
        }
        let kth2 = if out.len() > k {
            select_k_least(out, k, knn_bin_scale(radius))
        } else {
            out.iter().map(|n| n.dist_sq).fold(0.0, f64::max)
        };
        // learn how far the k-th neighbour really is, relative to the uniform estimate
        let kth = kth2.sqrt();
        if uniform > 0.0 && kth.is_finite() {
            let r = self.knn_ratio.get();
            self.knn_ratio.set(r + (kth / uniform - r) * KNN_RATIO_RATE);
        }
    }
}

/// The factor that maps a squared distance in [0, r²] to its bin.
fn knn_bin_scale(radius: f64) -> f64 {
    let r2 = radius * radius;
    if r2 > 0.0 {
        KNN_BINS as f64 / r2
    } else {
        0.0
    }
}

/// The bin of squared distance `d2` ≥ 0: `d2 · scale` rounded to the nearest integer, at
/// most `KNN_BINS − 1` (monotone in `d2`, which is all the selection needs). Rounded by adding
/// 2⁵² (the sum's low mantissa bits are the integer), which is cheaper than a saturating
/// float-to-integer cast.
#[inline]
fn knn_bin(d2: f64, scale: f64) -> usize {
    const TOP: f64 = (KNN_BINS - 1) as f64;
    const ROUND: f64 = 4_503_599_627_370_496.0; // 2⁵²
    let t = d2 * scale;
    // a plain compare-select (one `minsd`), not f64::min with its NaN handling
    #[allow(clippy::manual_clamp)]
    let t = if t < TOP { t } else { TOP };
    ((t + ROUND).to_bits() & 0xff) as usize
}

/// Keeps the `k` least of `v` in the order (squared distance, index), `k < v.len()`, in their
/// order in `v`, and returns the k-th least squared distance. A radix step over [`knn_bin`]
/// bins (squared distances uniform on [0, r²], `scale` = bins / r²) finds the bin holding the
/// k-th least (the bins below it hold fewer than k), a select inside that bin finds the k-th
/// least key itself, and a stable pass keeps the keys up to it. Keys are unique (indices
/// are), so exactly `k` are kept, and the kept order does not depend on the bins (so neither
/// on the query radius). The passes are branch-free.
fn select_k_least(v: &mut Vec<Neighbour>, k: usize, scale: f64) -> f64 {
    let mut counts = [0u32; KNN_BINS];
    for n in v.iter() {
        counts[knn_bin(n.dist_sq, scale)] += 1;
    }
    // b: the bin of the k-th least; the bins below it hold `below` < k elements
    let mut below = 0;
    let mut b = 0;
    while b + 1 < KNN_BINS && below + (counts[b] as usize) < k {
        below += counts[b] as usize;
        b += 1;
    }
    let need = k - below;
    // the k-th least key: the need-th least of bin b. Every element is written to the next
    // free slot, which only a member of bin b takes (past the buffer, the spare last slot
    // absorbs the writes and the bin is gathered again into a vector).
    let mut buf = [NO_NEIGHBOUR; SELECT_BUFFER + 1];
    let mut nb = 0usize;
    for n in v.iter() {
        buf[nb.min(SELECT_BUFFER)] = *n;
        nb += usize::from(knn_bin(n.dist_sq, scale) == b);
    }
    let mut spilled: Vec<Neighbour> = Vec::new();
    let in_bin: &mut [Neighbour] = if nb > SELECT_BUFFER {
        spilled.extend(v.iter().filter(|n| knn_bin(n.dist_sq, scale) == b));
        &mut spilled
    } else {
        &mut buf[..nb]
    };
    let (_, &mut kth, _) = in_bin.select_nth_unstable_by(need - 1, Neighbour::key_cmp);
    // bins are monotone in the distance: every key of a lower bin is below kth, every key of
    // a higher bin above it. Squared distances are never NaN or −0, so the float order is
    // the key order.
    let (kd, ki) = (kth.dist_sq, kth.item);
    let mut w = 0;
    for i in 0..v.len() {
        let n = v[i];
        v[w] = n;
        w += usize::from((n.dist_sq < kd) | ((n.dist_sq == kd) & (n.item <= ki)));
    }
    v.truncate(w);
    kd
}

/// Bin members [`select_k_least`] gathers without allocating.
const SELECT_BUFFER: usize = 64;

/// Bins of the radix step of the k-nearest selection.
const KNN_BINS: usize = 32;

/// Margin on the guessed k-th neighbour distance of [`NodeGrid::k_nearest`] (and on the
/// regrown radius of a retry). The guess already tracks the mean k-th distance found, so
/// about half the first scans hold k nodes; on the benchmark scenes (`dom bench plan`) a
/// second scan now and then costs fewer instructions than a wider margin on every scan.
pub const KNN_GUESS_MARGIN: f64 = 1.0;

/// Rate of the running mean of (k-th neighbour distance / uniform estimate) that scales the
/// [`NodeGrid::k_nearest`] radius guess.
pub const KNN_RATIO_RATE: f64 = 0.125;

/// Relative slack (of 1 + r², px²) on the squared half-width of a row's span in the disc
/// scans: covers round-off (the scanned cells only need to be a superset of the disc's).
const ROW_SLACK_REL: f64 = 1e-9;

/// Least growth of the [`NodeGrid::k_nearest`] radius when a query held fewer than k nodes.
pub const KNN_GROWTH: f64 = 1.2;

fn dist_sq(q: Point, e: &Entry) -> f64 {
    let (dx, dy) = (e.x - q.x, e.y - q.y);
    dx * dx + dy * dy
}

/// `floor(f)` clamped to `[0, n)` (NaN goes to 0).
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

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::Rng;

    fn brute(pts: &[Point], q: Point) -> Vec<Neighbour> {
        let mut v: Vec<Neighbour> = pts
            .iter()
            .enumerate()
            .map(|(i, p)| Neighbour {
                item: i as u32,
                dist_sq: p.dist_sq(q),
            })
            .collect();
        v.sort_by(Neighbour::key_cmp);
        v
    }

    fn sorted(mut v: Vec<Neighbour>) -> Vec<Neighbour> {
        v.sort_by(Neighbour::key_cmp);
        v
    }

    #[test]
    fn queries_match_brute_force() {
        for (n, expected, clustered) in [(1, 1000, false), (40, 5000, true), (3000, 3000, false)] {
            let mut rng = Rng::new(n as u64);
            let (w, h) = (500.0, 300.0);
            let mut g = NodeGrid::new(w, h, expected, 0.6 * w * h);
            let mut pts = Vec::new();
            for i in 0..n {
                let p = if clustered {
                    Point::new(rng.range(10.0, 60.0), rng.range(5.0, 40.0))
                } else {
                    Point::new(rng.range(0.0, w), rng.range(0.0, h))
                };
                // a few exact duplicates and border points
                let p = match i % 97 {
                    5 if i > 0 => pts[0],
                    7 => Point::new(w, h),
                    _ => p,
                };
                g.add(p, i as u32);
                pts.push(p);
            }
            let mut out = Vec::new();
            assert_eq!(g.nearest(Point::new(f64::NAN, 1.0)), None);
            for t in 0..300 {
                let q = if t % 50 == 0 {
                    pts[0]
                } else {
                    Point::new(rng.range(0.0, w), rng.range(0.0, h))
                };
                let all = brute(&pts, q);
                assert_eq!(g.nearest(q), Some(all[0]), "nearest of {q:?}");
                for radius in [0.0, 7.0, 25.0, 90.0, 1e4] {
                    g.within(q, radius, &mut out);
                    let want: Vec<_> = all
                        .iter()
                        .copied()
                        .filter(|x| x.dist_sq <= radius * radius)
                        .collect();
                    assert_eq!(sorted(out.clone()), want, "within {radius} of {q:?}");
                    for k in [1, 5, 50] {
                        g.k_nearest(q, k, radius, &mut out);
                        let want: Vec<_> = want.iter().copied().take(k).collect();
                        assert_eq!(sorted(out.clone()), want, "{k} nearest ≤ {radius} of {q:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn an_empty_grid_answers_nothing() {
        let g = NodeGrid::new(100.0, 50.0, 10, 0.0);
        let mut out = vec![Neighbour {
            item: 3,
            dist_sq: 1.0,
        }];
        assert!(g.is_empty());
        assert_eq!(g.nearest(Point::new(1.0, 1.0)), None);
        g.within(Point::new(1.0, 1.0), 10.0, &mut out);
        assert!(out.is_empty());
        g.k_nearest(Point::new(1.0, 1.0), 3, 10.0, &mut out);
        assert!(out.is_empty());
    }
}
