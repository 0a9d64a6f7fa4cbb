//! The deformable object: a particle mesh in the image plane and its XPBD constraints.
//!
//! * `sheet` and `strip` are triangulated grids (alternating diagonals) with unilateral
//!   structural edges (separate compliance in stretch and compression), shear edges (each
//!   cell's triangulation diagonal, alternating) and a unilateral triangle-area term with a rigid floor that keeps triangles
//!   from collapsing or inverting. A `strip` also has a bending term along its length.
//! * `cable` (and any grid with one row) is a chain with unilateral edges and bending.
//!
//! Particles have unit mass; positions are image px, velocities px/s. Material points
//! (grasps, feedback points, anchors) are located in the rest frame by barycentric
//! coordinates of a triangle (or a segment for a chain), so they move with the mesh.

use dom_proto::geom::Point;
use dom_proto::scenario::{MaterialSpec, ObjectKind, ObjectSpec};

/// Rest length of a mesh cell the default resolution aims at, px.
pub const DEFAULT_NODE_SPACING_PX: f64 = 10.0;
/// Largest number of nodes along one side of the grid the default resolution produces.
pub const MAX_DEFAULT_NODES: usize = 60;
/// How many constraints just before one the solve order keeps free of its particles where it
/// can (see `Mesh::prepare`): a Gauss–Seidel sweep whose neighbouring constraints share no
/// particle lets the CPU overlap them instead of waiting for each position update.
pub const SOLVE_INDEPENDENCE_WINDOW: usize = 4;

/// A distance constraint between two particles.
#[derive(Clone, Debug)]
pub(crate) struct DistanceC {
    pub i: usize,
    pub j: usize,
    pub rest: f64,
    /// Compliance when stretched (length > rest), px per unit force.
    pub alpha_stretch: f64,
    /// Compliance when compressed (length < rest), px per unit force.
    pub alpha_compress: f64,
    /// Whether this is a structural (grid-line) edge: its stretch is the object's strain.
    pub structural: bool,
    /// Cached by [`Mesh::prepare`]: inverse masses and the XPBD gains
    /// 1 / (wᵢ + wⱼ + α / h²) in stretch and in compression.
    pub wi: f64,
    pub wj: f64,
    pub k_stretch: f64,
    pub k_compress: f64,
}

/// The part of a distance constraint the solver reads every sweep, packed small so the
/// whole set stays in the L1 cache.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DistHot {
    i: u32,
    j: u32,
    rest: f64,
    wi: f64,
    wj: f64,
    k_stretch: f64,
    k_compress: f64,
}

/// The part of an area constraint the solver reads every sweep (active triangles only).
#[derive(Clone, Copy, Debug)]
pub(crate) struct AreaHot {
    t: [u32; 3],
    /// Half the sign of the rest area: the area is `s · (pⱼ − pᵢ) × (pₖ − pᵢ)`.
    s: f64,
    /// |rest area| and the rigid floor, px².
    a0: f64,
    floor: f64,
    /// Inverse masses of the nodes.
    w: [f64; 3],
}

/// A triangle-area constraint.
#[derive(Clone, Debug)]
pub(crate) struct AreaC {
    pub t: [usize; 3],
    /// Sign of the rest area (signed in the image frame), |rest area| (px²), the rigid
    /// floor (px²) and, cached by [`Mesh::prepare`], the nodes' inverse masses.
    pub sign: f64,
    pub a0: f64,
    pub floor: f64,
    pub w: [f64; 3],
}

/// A bending constraint on the turning angle at `j` between `i → j` and `j → k`.
#[derive(Clone, Debug)]
pub(crate) struct BendC {
    pub i: usize,
    pub j: usize,
    pub k: usize,
}

/// A material point: barycentric coordinates on up to three nodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialPoint {
    pub nodes: [usize; 3],
    pub weights: [f64; 3],
}

impl MaterialPoint {
    /// Its position given particle positions, px.
    pub fn position(&self, x: &[Point]) -> Point {
        let mut p = Point::ZERO;
        for k in 0..3 {
            p += x[self.nodes[k]] * self.weights[k];
        }
        p
    }
}

/// The particle mesh and its constraints.
#[derive(Clone, Debug)]
pub struct Mesh {
    pub kind: ObjectKind,
    /// Nodes along the length.
    pub nx: usize,
    /// Nodes across (1 for a chain).
    pub ny: usize,
    /// Rest positions in the object's rest frame, px.
    pub rest: Vec<Point>,
    /// Rest positions in the image, px.
    pub rest_image: Vec<Point>,
    /// Current positions, px.
    pub x: Vec<Point>,
    /// Positions at the start of the current substep, px.
    pub prev: Vec<Point>,
    /// Velocities, px/s.
    pub v: Vec<Point>,
    /// Inverse masses (1 free, 0 held by a gripper or anchored).
    pub w: Vec<f64>,
    pub(crate) dist: Vec<DistanceC>,
    /// Solver copy of the active (not fully held) distance constraints, set by
    /// [`Mesh::prepare`].
    hot: Vec<DistHot>,
    pub(crate) areas: Vec<AreaC>,
    /// Solver copy of the area constraints with a free node, set by [`Mesh::prepare`].
    area_hot: Vec<AreaHot>,
    pub(crate) bends: Vec<BendC>,
    pub(crate) alpha_bend: f64,
    pub(crate) alpha_area: f64,
    /// Triangles (empty for a chain).
    pub triangles: Vec<[usize; 3]>,
    /// Elements whose strain is reported: triangles' structural edges, or chain segments.
    /// Each element lists its distance constraints.
    pub(crate) elements: Vec<Vec<usize>>,
    /// Boundary edges (node pairs) that take part in edge–obstacle contact.
    pub boundary_edges: Vec<[usize; 2]>,
    /// The outer boundary as a closed loop of nodes (a grid), or the chain's nodes in order.
    pub boundary_loop: Vec<usize>,
    /// Half the thickness of a chain (its contact radius), px; 0 for a grid.
    pub radius: f64,
    /// Node spacing along the length and across, px.
    pub spacing: [f64; 2],
}

/// The resolution used for an object: the material's, else about one node per
/// [`DEFAULT_NODE_SPACING_PX`].
pub fn resolution(obj: &ObjectSpec) -> [usize; 2] {
    let chain = obj.kind == ObjectKind::Cable;
    let auto = |len: f64| {
        ((len / DEFAULT_NODE_SPACING_PX).round() as usize + 1).clamp(2, MAX_DEFAULT_NODES)
    };
    let r = obj
        .material
        .resolution
        .unwrap_or([auto(obj.size[0]), auto(obj.size[1])]);
    if chain {
        [r[0].max(2), 1]
    } else {
        [r[0].max(2), r[1].max(1)]
    }
}

impl Mesh {
    /// Builds the mesh of `obj` at rest.
    pub fn new(obj: &ObjectSpec) -> Mesh {
        let [nx, ny] = resolution(obj);
        let m: &MaterialSpec = &obj.material;
        let c = m.compliances(obj.kind);
        let (len, wid) = (obj.size[0], obj.size[1]);
        let dx = len / (nx - 1) as f64;
        let dy = if ny > 1 { wid / (ny - 1) as f64 } else { 0.0 };
        let idx = |i: usize, j: usize| j * nx + i;
        let mut rest = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let y = if ny > 1 { j as f64 * dy } else { wid * 0.5 };
                rest.push(Point::new(i as f64 * dx, y));
            }
        }
        let rest_image: Vec<Point> = rest.iter().map(|&p| obj.rest_to_image(p)).collect();
        let n = rest.len();
        let mut mesh = Mesh {
            kind: obj.kind,
            nx,
            ny,
            rest: rest.clone(),
            x: rest_image.clone(),
            prev: rest_image.clone(),
            rest_image,
            v: vec![Point::ZERO; n],
            w: vec![1.0; n],
            dist: Vec::new(),
            hot: Vec::new(),
            areas: Vec::new(),
            area_hot: Vec::new(),
            bends: Vec::new(),
            alpha_bend: c.bend,
            alpha_area: c.area,
            triangles: Vec::new(),
            elements: Vec::new(),
            boundary_edges: Vec::new(),
            boundary_loop: Vec::new(),
            radius: if ny == 1 { wid * 0.5 } else { 0.0 },
            spacing: [dx, dy],
        };
        let add = |mesh: &mut Mesh, i: usize, j: usize, a_s: f64, a_c: f64, structural: bool| {
            let r = mesh.rest[i].dist(mesh.rest[j]);
            mesh.dist.push(DistanceC {
                i,
                j,
                rest: r,
                alpha_stretch: a_s,
                alpha_compress: a_c,
                structural,
                wi: 1.0,
                wj: 1.0,
                k_stretch: 0.0,
                k_compress: 0.0,
            });
            mesh.dist.len() - 1
        };
        if ny == 1 {
            for i in 0..nx - 1 {
                let e = add(&mut mesh, i, i + 1, c.stretch, c.compression, true);
                mesh.elements.push(vec![e]);
                mesh.boundary_edges.push([i, i + 1]);
            }
            for i in 1..nx - 1 {
                mesh.bends.push(BendC {
                    i: i - 1,
                    j: i,
                    k: i + 1,
                });
            }
            mesh.boundary_loop = (0..nx).collect();
            return mesh;
        }
        // Structural edges, remembered by their cell side for the elements.
        let mut h_edge = vec![0usize; (nx - 1) * ny];
        let mut v_edge = vec![0usize; nx * (ny - 1)];
        for j in 0..ny {
            for i in 0..nx - 1 {
                h_edge[j * (nx - 1) + i] = add(
                    &mut mesh,
                    idx(i, j),
                    idx(i + 1, j),
                    c.stretch,
                    c.compression,
                    true,
                );
            }
        }
        for j in 0..ny - 1 {
            for i in 0..nx {
                v_edge[j * nx + i] = add(
                    &mut mesh,
                    idx(i, j),
                    idx(i, j + 1),
                    c.stretch,
                    c.compression,
                    true,
                );
            }
        }
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                let (a, b, cc, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
                // Shear: the cell's triangulation diagonal (alternating from cell to cell).
                if (i + j) % 2 == 0 {
                    add(&mut mesh, a, cc, c.shear, c.compression, false);
                } else {
                    add(&mut mesh, b, d, c.shear, c.compression, false);
                }
                let (top, bottom) = (h_edge[j * (nx - 1) + i], h_edge[(j + 1) * (nx - 1) + i]);
                let (left, right) = (v_edge[j * nx + i], v_edge[j * nx + i + 1]);
                let tris = if (i + j) % 2 == 0 {
                    [
                        ([a, b, cc], vec![top, right]),
                        ([a, cc, d], vec![bottom, left]),
                    ]
                } else {
                    [
                        ([a, b, d], vec![top, left]),
                        ([b, cc, d], vec![right, bottom]),
                    ]
                };
                for (t, edges) in tris {
                    let ra = signed_area(
                        mesh.rest_image[t[0]],
                        mesh.rest_image[t[1]],
                        mesh.rest_image[t[2]],
                    );
                    mesh.areas.push(AreaC {
                        t,
                        sign: ra.signum(),
                        a0: ra.abs(),
                        floor: m.min_area_ratio * ra.abs(),
                        w: [1.0; 3],
                    });
                    mesh.triangles.push(t);
                    mesh.elements.push(edges);
                }
            }
        }
        if obj.kind == ObjectKind::Strip {
            for j in 0..ny {
                for i in 1..nx - 1 {
                    mesh.bends.push(BendC {
                        i: idx(i - 1, j),
                        j: idx(i, j),
                        k: idx(i + 1, j),
                    });
                }
            }
        }
        // Outer boundary loop: top row, right column, bottom row back, left column up.
        let mut lp = Vec::new();
        for i in 0..nx {
            lp.push(idx(i, 0));
        }
        for j in 1..ny {
            lp.push(idx(nx - 1, j));
        }
        for i in (0..nx - 1).rev() {
            lp.push(idx(i, ny - 1));
        }
        for j in (1..ny - 1).rev() {
            lp.push(idx(0, j));
        }
        for k in 0..lp.len() {
            mesh.boundary_edges.push([lp[k], lp[(k + 1) % lp.len()]]);
        }
        mesh.boundary_loop = lp;
        mesh
    }

    /// Whether the mesh is a chain (one row of nodes).
    pub fn is_chain(&self) -> bool {
        self.ny == 1
    }

    /// Locates a rest-frame material point (px) in the mesh.
    pub fn locate(&self, at: Point) -> MaterialPoint {
        let (nx, ny) = (self.nx, self.ny);
        let [dx, dy] = self.spacing;
        let fi = (at.x / dx).clamp(0.0, (nx - 1) as f64);
        let i = (fi.floor() as usize).min(nx - 2);
        if ny == 1 {
            let t = (fi - i as f64).clamp(0.0, 1.0);
            return MaterialPoint {
                nodes: [i, i + 1, i + 1],
                weights: [1.0 - t, t, 0.0],
            };
        }
        let fj = (at.y / dy).clamp(0.0, (ny - 1) as f64);
        let j = (fj.floor() as usize).min(ny - 2);
        let cell = j * (nx - 1) + i;
        for t in [2 * cell, 2 * cell + 1] {
            let tri = self.triangles[t];
            let b = barycentric(at, self.rest[tri[0]], self.rest[tri[1]], self.rest[tri[2]]);
            if b.iter().all(|&w| w >= -1e-9) {
                return MaterialPoint {
                    nodes: tri,
                    weights: b.map(|w| w.max(0.0)),
                };
            }
        }
        // On a shared edge with rounding: take the first triangle, clamped.
        let tri = self.triangles[2 * cell];
        let b = barycentric(at, self.rest[tri[0]], self.rest[tri[1]], self.rest[tri[2]]);
        let b = b.map(|w| w.max(0.0));
        let s: f64 = b.iter().sum();
        MaterialPoint {
            nodes: tri,
            weights: b.map(|w| w / s),
        }
    }

    /// Caches inverse masses and XPBD gains for substep `h` (s) and reorders the distance
    /// constraints; call once after setting `w`, before taking constraint indices.
    pub(crate) fn prepare(&mut self, h: f64) {
        // Graph distance (in edges) of every node from a held or anchored one.
        let n = self.x.len();
        let mut adj = vec![Vec::new(); n];
        for c in &self.dist {
            adj[c.i].push(c.j);
            adj[c.j].push(c.i);
        }
        let mut hops = vec![usize::MAX; n];
        let mut queue: std::collections::VecDeque<usize> =
            (0..n).filter(|&i| self.w[i] == 0.0).collect();
        for &i in &queue {
            hops[i] = 0;
        }
        while let Some(i) = queue.pop_front() {
            for &j in &adj[i] {
                if hops[j] == usize::MAX {
                    hops[j] = hops[i] + 1;
                    queue.push_back(j);
                }
            }
        }
        // Solve order: outward from the held and anchored particles, so one Gauss–Seidel
        // sweep carries a pull across the whole mesh. `elements` follow the renumbering.
        // Within one distance from the held particles, constraints are interleaved so that
        // neighbours in the sweep share no particle (see [`SOLVE_INDEPENDENCE_WINDOW`]).
        let level = |c: &DistanceC| hops[c.i].min(hops[c.j]);
        let mut order: Vec<usize> = (0..self.dist.len()).collect();
        order.sort_by_key(|&e| level(&self.dist[e]));
        let order = interleave(
            &order,
            |e| [self.dist[e].i, self.dist[e].j, self.dist[e].j],
            |e| level(&self.dist[e]),
        );
        let mut new_index = vec![0; order.len()];
        for (k, &e) in order.iter().enumerate() {
            new_index[e] = k;
        }
        self.dist = order.iter().map(|&e| self.dist[e].clone()).collect();
        for el in &mut self.elements {
            for e in el.iter_mut() {
                *e = new_index[*e];
            }
        }
        for a in &mut self.areas {
            a.w = a.t.map(|i| self.w[i]);
        }
        let active: Vec<usize> = (0..self.areas.len())
            .filter(|&k| self.areas[k].w.iter().sum::<f64>() != 0.0)
            .collect();
        self.area_hot = interleave(&active, |k| self.areas[k].t, |_| 0)
            .into_iter()
            .map(|k| {
                let a = &self.areas[k];
                AreaHot {
                    t: a.t.map(|i| i as u32),
                    s: 0.5 * a.sign,
                    a0: a.a0,
                    floor: a.floor,
                    w: a.w,
                }
            })
            .collect();
        let inv_h2 = 1.0 / (h * h);
        for c in &mut self.dist {
            c.wi = self.w[c.i];
            c.wj = self.w[c.j];
            let ws = c.wi + c.wj;
            if ws == 0.0 {
                c.k_stretch = 0.0;
                c.k_compress = 0.0;
            } else {
                c.k_stretch = 1.0 / (ws + c.alpha_stretch * inv_h2);
                c.k_compress = 1.0 / (ws + c.alpha_compress * inv_h2);
            }
        }
        self.hot = self
            .dist
            .iter()
            .filter(|c| c.k_stretch != 0.0)
            .map(|c| DistHot {
                i: c.i as u32,
                j: c.j as u32,
                rest: c.rest,
                wi: c.wi,
                wj: c.wj,
                k_stretch: c.k_stretch,
                k_compress: c.k_compress,
            })
            .collect();
    }

    /// One XPBD pass over every constraint, with substep `h` (s). Needs [`Mesh::prepare`].
    pub(crate) fn solve(&mut self, h: f64) {
        let inv_h2 = 1.0 / (h * h);
        let x = &mut self.x;
        let w = &self.w;
        for c in &self.hot {
            let (i, j) = (c.i as usize, c.j as usize);
            let d = x[i] - x[j];
            let len2 = d.norm_sq();
            if len2 < 1e-24 {
                continue;
            }
            let len = len2.sqrt();
            let cval = len - c.rest;
            let k = if cval > 0.0 {
                c.k_stretch
            } else {
                c.k_compress
            };
            let n = d * (-cval * k / len);
            x[i] += n * c.wi;
            x[j] -= n * c.wj;
        }
        let alpha_area = self.alpha_area * inv_h2;
        for a in &self.area_hot {
            let [wi, wj, wk] = a.w;
            let [i, j, k] = a.t.map(|i| i as usize);
            let (pi, pj, pk) = (x[i], x[j], x[k]);
            let u = pj - pi;
            let v = pk - pi;
            let s = a.s;
            let area = s * u.cross(v);
            if area >= a.a0 {
                continue;
            }
            let (cval, alpha) = if area < a.floor {
                (area - a.floor, 0.0)
            } else {
                (area - a.a0, alpha_area)
            };
            // Gradients of the (sign-corrected) area.
            let gj = Point::new(v.y * s, -v.x * s);
            let gk = Point::new(-u.y * s, u.x * s);
            let gi = -(gj + gk);
            let den = wi * gi.norm_sq() + wj * gj.norm_sq() + wk * gk.norm_sq() + alpha;
            if den < 1e-12 {
                continue;
            }
            let dl = -cval / den;
            x[i] += gi * (wi * dl);
            x[j] += gj * (wj * dl);
            x[k] += gk * (wk * dl);
        }
        if !self.bends.is_empty() {
            let alpha = self.alpha_bend * inv_h2;
            for b in &self.bends {
                let (wi, wj, wk) = (w[b.i], w[b.j], w[b.k]);
                if wi + wj + wk == 0.0 {
                    continue;
                }
                let a = x[b.j] - x[b.i];
                let bb = x[b.k] - x[b.j];
                let (la, lb) = (a.norm_sq(), bb.norm_sq());
                if la < 1e-12 || lb < 1e-12 {
                    continue;
                }
                let theta = a.cross(bb).atan2(a.dot(bb));
                let gi = a.perp() / la;
                let gk = bb.perp() / lb;
                let gj = -(gi + gk);
                let den = wi * gi.norm_sq() + wj * gj.norm_sq() + wk * gk.norm_sq() + alpha;
                let dl = -theta / den;
                x[b.i] += gi * (wi * dl);
                x[b.j] += gj * (wj * dl);
                x[b.k] += gk * (wk * dl);
            }
        }
    }

    /// Stretch ratio (length / rest length) of distance constraint `e`.
    pub(crate) fn stretch_ratio(&self, e: usize) -> f64 {
        let c = &self.dist[e];
        self.x[c.i].dist_sq(self.x[c.j]).sqrt() / c.rest
    }

    /// Per element (triangle, or chain segment) the largest stretch ratio of its structural
    /// edges.
    pub fn element_stretch(&self) -> Vec<f64> {
        self.elements
            .iter()
            .map(|es| {
                es.iter()
                    .map(|&e| self.stretch_ratio(e))
                    .fold(0.0, f64::max)
            })
            .collect()
    }

    /// The silhouette: the outer boundary of a grid, or the outline of a chain of its
    /// thickness, as polygon vertices, px.
    pub fn contour(&self) -> Vec<Point> {
        if !self.is_chain() {
            return self.boundary_loop.iter().map(|&i| self.x[i]).collect();
        }
        let n = self.nx;
        let mut left = Vec::with_capacity(n);
        let mut right = Vec::with_capacity(n);
        for i in 0..n {
            let a = self.x[i.saturating_sub(1)];
            let b = self.x[(i + 1).min(n - 1)];
            let t = (b - a).normalized().unwrap_or(Point::new(1.0, 0.0));
            let nrm = t.perp() * self.radius;
            left.push(self.x[i] + nrm);
            right.push(self.x[i] - nrm);
        }
        right.reverse();
        left.extend(right);
        left
    }
}

/// A solve order of `items` (already in the order wanted) in which no item shares a node
/// with the [`SOLVE_INDEPENDENCE_WINDOW`] items before it, where that is possible without
/// taking an item ahead of one with a lower `level`. Greedy and deterministic: at each place
/// it takes the first remaining item of the lowest remaining level that is independent of
/// the window, else the first remaining one.
fn interleave(
    items: &[usize],
    nodes: impl Fn(usize) -> [usize; 3],
    level: impl Fn(usize) -> usize,
) -> Vec<usize> {
    let mut left: Vec<usize> = items.to_vec();
    let mut out: Vec<usize> = Vec::with_capacity(items.len());
    while !left.is_empty() {
        let lowest = level(left[0]);
        let window = &out[out.len().saturating_sub(SOLVE_INDEPENDENCE_WINDOW)..];
        let free = |k: usize| {
            let n = nodes(k);
            window.iter().all(|&o| {
                let m = nodes(o);
                n.iter().all(|a| !m.contains(a))
            })
        };
        let pick = left
            .iter()
            .take_while(|&&k| level(k) == lowest)
            .position(|&k| free(k))
            .unwrap_or(0);
        out.push(left.remove(pick));
    }
    out
}

/// Signed area of a triangle, px² (sign depends on orientation).
pub(crate) fn signed_area(a: Point, b: Point, c: Point) -> f64 {
    0.5 * (b - a).cross(c - a)
}

/// Barycentric coordinates of `p` in the triangle `(a, b, c)`.
fn barycentric(p: Point, a: Point, b: Point, c: Point) -> [f64; 3] {
    let d = (b - a).cross(c - a);
    if d.abs() < 1e-12 {
        return [1.0, 0.0, 0.0];
    }
    let wb = (p - a).cross(c - a) / d;
    let wc = (b - a).cross(p - a) / d;
    [1.0 - wb - wc, wb, wc]
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::Scenario;

    fn obj(kind: &str, size: [f64; 2]) -> ObjectSpec {
        let s = Scenario::from_toml_str(&format!(
            "name = \"t\"\n[workspace]\nwidth = 640\nheight = 480\n[object]\nkind = \"{kind}\"\n\
             origin = [100, 100]\nsize = [{}, {}]\nrotation_deg = 30\n\
             [[object.grasps]]\narm = \"left\"\nat = [0, 0]\n\
             [[object.feedback]]\nid = \"s1\"\nat = [10, 5]\n",
            size[0], size[1]
        ))
        .unwrap();
        s.object.unwrap()
    }

    #[test]
    fn located_material_points_sit_where_the_rest_frame_says() {
        for (kind, size) in [("sheet", [120.0, 80.0]), ("strip", [200.0, 20.0])] {
            let o = obj(kind, size);
            let m = Mesh::new(&o);
            for at in [
                Point::new(0.0, 0.0),
                Point::new(37.3, 11.1),
                Point::new(size[0], size[1]),
                Point::new(size[0] * 0.5, size[1]),
            ] {
                let mp = m.locate(at);
                let p = mp.position(&m.x);
                assert!(p.dist(o.rest_to_image(at)) < 1e-9, "{kind} {at:?}");
                assert!((mp.weights.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            }
        }
        let o = obj("cable", [200.0, 6.0]);
        let m = Mesh::new(&o);
        assert!(m.is_chain());
        let mp = m.locate(Point::new(55.0, 3.0));
        assert!(
            mp.position(&m.x)
                .dist(o.rest_to_image(Point::new(55.0, 3.0)))
                < 1e-9
        );
    }

    #[test]
    fn contour_is_the_outer_boundary_and_rest_is_unstrained() {
        let o = obj("sheet", [120.0, 80.0]);
        let m = Mesh::new(&o);
        assert_eq!(m.nx, 13);
        assert_eq!(m.ny, 9);
        let c = m.contour();
        assert_eq!(c.len(), 2 * (13 + 9) - 4);
        let poly = dom_proto::Polygon::new(c).unwrap();
        assert!((poly.area() - 120.0 * 80.0).abs() < 1e-6);
        assert!(m.element_stretch().iter().all(|&s| (s - 1.0).abs() < 1e-12));
        assert_eq!(m.element_stretch().len(), 2 * 12 * 8);
    }

    #[test]
    fn strain_elements_are_structural_edges_of_a_whole_node_spacing() {
        // The strain metric divides by these rest lengths: none may be a short diagonal or
        // a degenerate edge.
        for (kind, size) in [
            ("sheet", [200.0, 160.0]),
            ("strip", [240.0, 24.0]),
            ("cable", [200.0, 6.0]),
        ] {
            let m = Mesh::new(&obj(kind, size));
            let min_spacing = if m.is_chain() {
                m.spacing[0]
            } else {
                m.spacing[0].min(m.spacing[1])
            };
            assert!(!m.elements.is_empty());
            for el in &m.elements {
                assert!(!el.is_empty());
                for &e in el {
                    let c = &m.dist[e];
                    assert!(c.structural, "{kind}: element edge {e} is not structural");
                    assert!(
                        c.rest >= min_spacing * (1.0 - 1e-12),
                        "{kind}: rest {}",
                        c.rest
                    );
                }
            }
        }
    }

    #[test]
    fn compression_is_soft_and_stretch_is_stiff() {
        // One substep on a single free edge: stretch is corrected almost fully, compression
        // only a little.
        let mut o = obj("cable", [10.0, 6.0]);
        o.material.resolution = Some([2, 1]);
        o.material.compression_compliance = Some(1e-3);
        let mut m = Mesh::new(&o);
        m.prepare(1e-3);
        assert_eq!(m.dist.len(), 1);
        let dir = (m.x[1] - m.x[0]) / 10.0;
        m.x[1] = m.x[0] + dir * 11.0;
        m.solve(1e-3);
        assert!((m.x[0].dist(m.x[1]) / 10.0 - 1.0).abs() < 1e-3);
        m.x[1] = m.x[0] + dir * 9.0;
        m.solve(1e-3);
        assert!(m.x[0].dist(m.x[1]) < 9.1);
    }
}
