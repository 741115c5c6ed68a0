//! Turning the scene's fluid bodies into particles on a lattice with one particle per Δx².
//!
//! The lattice is hexagonal (rows √3/2 apart, odd rows shifted by half a spacing). The
//! pressure force E4 is the gradient of a repulsive pair potential g V_i V_j W_ij, and a
//! square lattice of such particles is unstable: measured here, round-off grows by e¹⁰ a
//! second in a lake at rest and the lattice shears into a hexagonal one. The hexagonal
//! lattice is the stable arrangement, so still water starts and stays still.
//!
//! Each particle gets the volume of the water column above its lattice cell,
//! V_i = (depth at p_i) · A_cell, so the total volume is exactly the body's volume on the
//! lattice. (Generation to a flat level with iterated volumes, F1, refines this.)

use serde::{Deserialize, Serialize};

use crate::geometry::{Rect, point_in_ring};
use crate::world::dry_edges::{DryEdges, EdgeMap, Ground};
use crate::world::particles::Particles;
use crate::world::terrain::Terrain;
use crate::world::walls::Walls;

/// `[[fluid]]`: one initial water body.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// An axis-aligned rectangle.
    #[serde(default)]
    pub rectangle: Option<Rect>,
    /// A simple polygon, vertices `[x, y]` in metres, either winding.
    #[serde(default)]
    pub polygon: Option<Vec<[f64; 2]>>,
    /// Water depth h (m), uniform.
    #[serde(default)]
    pub depth: Option<f64>,
    /// Water surface elevation η = b + h (m): fills wherever the bed is lower.
    #[serde(default)]
    pub level: Option<f64>,
    /// Initial velocity (m/s).
    #[serde(default)]
    pub velocity: [f64; 2],
    /// Whether the body starts at rest at its level, so that the balanced pressure form
    /// measures pressure against it (`world::rest`). Default: decided from the body's outline
    /// (at rest when nothing but walls, dry terrain or water at the same level holds it in).
    #[serde(default)]
    pub rest: Option<bool>,
    /// A Gaussian hump on the surface of a body filled to a `level`, for waves from rest:
    /// η = level + height · exp(−(r / radius)²).
    #[serde(default)]
    pub hump: Option<Hump>,
}

/// `hump = { at = [x, y], radius = r, height = a }` (m).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Hump {
    /// Centre (m).
    pub at: [f64; 2],
    /// e-folding radius (m).
    pub radius: f64,
    /// Height above the level at the centre (m); negative for a trough.
    pub height: f64,
}

impl Hump {
    /// The hump's height at `p` (m).
    pub fn at(&self, p: [f64; 2]) -> f64 {
        let r2 = (p[0] - self.at[0]).powi(2) + (p[1] - self.at[1]).powi(2);
        self.height * (-r2 / (self.radius * self.radius)).exp()
    }
}

/// Lattice particles keep this many Δx from a wall; the wall layer fills the strip between.
const LATTICE_CLEARANCE: f64 = 1.0;
/// The wall layer runs this many Δx from its wall, a particle every Δx along it ...
const LAYER_OFFSET: f64 = 0.5;
/// ... at least this many Δx from any wall (offset points past a corner are dropped) ...
const LAYER_CLEARANCE: f64 = 0.45;
/// ... and this many Δx from each other (layers of walls meeting at a corner overlap).
const LAYER_SPACING: f64 = 0.7;
/// A lattice particle closer than this many Δx to a layer particle is dropped.
const CROWD: f64 = 0.5;

/// Appends the particles of one fluid body; returns how many were added. In 1D
/// (`dim` = 1) the body's x-extent is filled along y = 0 and V_i is a volume per unit width.
pub fn fill(spec: &FluidSpec, dx: f64, dim: u8, terrain: &Terrain, out: &mut Particles) -> usize {
    fill_between(spec, dx, dim, terrain, None, None, out)
}

/// How a body is generated finer towards its dry edges (`world::dry_edges`): the choice, and
/// what lies round the body.
pub struct Grading<'a> {
    /// The band and the finest spacing.
    pub edges: DryEdges,
    /// True where another body has water (its edge there is a contact, not a dry edge).
    pub others: &'a dyn Fn([f64; 2]) -> bool,
    /// The periodic axes (m): a body cut by a seam continues across it.
    pub period: [Option<[f64; 2]>; 2],
}

/// [`fill`] inside walls, so that the particles tile the water up to the walls: the lattice
/// keeps a spacing from every wall, and a layer of particles runs half a spacing from each
/// wall, one every Δx along it. A lattice merely clipped at the walls leaves a strip of
/// 0.4–1.3 Δx without particles along them, and water filled to a level there was missing:
/// 2.8 % of a 3 m box at Δx = 5 cm, 3.3 % of the Faroe sea at Δx = 1 km.
///
/// With `grading` (the choice and the body's [`edge_map`]), the lattice cells within its band
/// of a dry edge are halved towards it.
pub fn fill_between(
    spec: &FluidSpec,
    dx: f64,
    dim: u8,
    terrain: &Terrain,
    walls: Option<&Walls>,
    grading: Option<(DryEdges, &EdgeMap)>,
    out: &mut Particles,
) -> usize {
    let before = out.len();
    let walls = walls.filter(|w| dim == 2 && !w.is_empty());
    let Some((min, max)) = bounds(spec) else {
        return 0;
    };
    let (n, s) = lattice(min, max, dx, dim);
    let (rows, area) = if dim == 1 {
        (1, s[0])
    } else {
        (n[1], s[0] * s[1])
    };
    let graded = grading
        .filter(|(_, edges)| !edges.is_empty())
        .map(|(choice, edges)| Graded {
            spec,
            terrain,
            walls,
            dx,
            dim,
            choice,
            levels: choice.levels(dim),
            edges,
        });
    for j in 0..rows {
        for i in 0..n[0] {
            let shift = if dim == 2 && j % 2 == 1 { 0.25 } else { -0.25 };
            let p = [
                min[0] + (i as f64 + 0.5 + if dim == 2 { shift } else { 0.0 }) * s[0],
                if dim == 1 {
                    0.0
                } else {
                    min[1] + (j as f64 + 0.5) * s[1]
                },
            ];
            match &graded {
                Some(g) => g.place(p, s, 0, out),
                None => lattice_particle(spec, terrain, walls, dx, p, area, 1.0, out),
            }
        }
    }
    if let Some(w) = walls {
        wall_layer(spec, dx, terrain, w, out, before);
    }
    out.len() - before
}

/// The dry edges of a body: where its water (inside its outline, with a depth, in the walls'
/// water) borders land that is dry (no other body's water, clear of the walls). Empty for a
/// body with no outline.
pub fn edge_map(
    spec: &FluidSpec,
    dx: f64,
    dim: u8,
    terrain: &Terrain,
    walls: Option<&Walls>,
    g: &Grading,
) -> EdgeMap {
    let Some(bounds) = bounds(spec) else {
        return EdgeMap::none();
    };
    let wrap = |q: [f64; 2]| {
        let mut q = q;
        for (k, per) in g.period.iter().enumerate() {
            if let Some([a, b]) = *per {
                q[k] = a + (q[k] - a).rem_euclid(b - a);
            }
        }
        q
    };
    let ground = |q: [f64; 2]| {
        let q = wrap(q);
        if walls.is_some_and(|w| !w.contains(q)) {
            Ground::Other
        } else if wets(spec, dim, terrain, q) {
            Ground::Water
        } else if (g.others)(q) || walls.is_some_and(|w| !w.admits(q, 0.5 * dx)) {
            Ground::Other
        } else {
            Ground::Dry
        }
    };
    EdgeMap::find(bounds, dx, dim, g.edges.reach(dx), ground)
}

/// A body's lattice being generated finer towards its dry edges.
struct Graded<'a> {
    spec: &'a FluidSpec,
    terrain: &'a Terrain,
    walls: Option<&'a Walls>,
    dx: f64,
    dim: u8,
    choice: DryEdges,
    levels: u32,
    edges: &'a EdgeMap,
}

impl Graded<'_> {
    /// Places the cell of `size` (m) centred at `c`, of halving `level`: halved again while
    /// its spacing exceeds the target at its centre, else one particle with the cell's water
    /// and the reference depth of the target spacing.
    fn place(&self, c: [f64; 2], size: [f64; 2], level: u32, out: &mut Particles) {
        let frac = self
            .choice
            .fraction(self.edges.distance(c), self.dx, self.dim);
        if level < self.levels && frac < 0.5f64.powi(level as i32) {
            let half = [0.5 * size[0], 0.5 * size[1]];
            if self.dim == 1 {
                for o in [-0.25, 0.25] {
                    self.place([c[0] + o * size[0], 0.0], half, level + 1, out);
                }
            } else {
                // Two rows, the upper shifted by half a child's spacing against the lower:
                // the hexagonal pattern of the lattice (module doc), at half its spacing.
                for (oy, shift) in [(-0.25, -0.25), (0.25, 0.25)] {
                    for ox in [-0.25, 0.25] {
                        let q = [c[0] + ox * size[0] + shift * half[0], c[1] + oy * size[1]];
                        self.place(q, half, level + 1, out);
                    }
                }
            }
            return;
        }
        let area = if self.dim == 1 {
            size[0]
        } else {
            size[0] * size[1]
        };
        let support = frac.powi(self.dim as i32);
        lattice_particle(
            self.spec,
            self.terrain,
            self.walls,
            self.dx,
            c,
            area,
            support,
            out,
        );
    }
}

/// Appends the particle of the lattice cell of `area` (m², m in 1D) centred at `p`, if the
/// body has water there clear of the walls: V = depth · area, and the reference depth
/// `support` × depth (1 on the uniform lattice; graded cells take a smaller one, so their
/// supports follow their spacing).
#[allow(clippy::too_many_arguments)]
fn lattice_particle(
    spec: &FluidSpec,
    terrain: &Terrain,
    walls: Option<&Walls>,
    dx: f64,
    p: [f64; 2],
    area: f64,
    support: f64,
    out: &mut Particles,
) {
    if let Some(poly) = &spec.polygon
        && !point_in_ring(poly, p)
    {
        return;
    }
    if let Some(w) = walls
        && !w.admits(p, LATTICE_CLEARANCE * dx)
    {
        return;
    }
    let depth = depth_at(spec, terrain, p);
    if depth > 0.0 {
        out.push(p, spec.velocity, depth * area, depth);
        if support != 1.0 {
            *out.depth0.last_mut().expect("just pushed") = depth * support;
        }
    }
}

/// True when the body has water at `q`: inside its outline (in 1D, its x-extent) with a
/// depth there.
pub fn wets(spec: &FluidSpec, dim: u8, terrain: &Terrain, q: [f64; 2]) -> bool {
    inside(spec, dim, q) && depth_at(spec, terrain, q) > 0.0
}

/// True when `q` lies in the body's rectangle or polygon (in 1D, its x-extent).
fn inside(spec: &FluidSpec, dim: u8, q: [f64; 2]) -> bool {
    bounds(spec).is_some_and(|(min, max)| {
        (0..dim as usize).all(|k| q[k] >= min[k] && q[k] <= max[k])
            && spec
                .polygon
                .as_ref()
                .is_none_or(|poly| point_in_ring(poly, q))
    })
}

/// The water depth a body gives at `p` (m): its `depth`, or its level (with any hump) above
/// the bed.
fn depth_at(spec: &FluidSpec, terrain: &Terrain, p: [f64; 2]) -> f64 {
    match (spec.depth, spec.level) {
        (Some(d), _) => d,
        (None, Some(level)) => {
            level + spec.hump.map_or(0.0, |h| h.at(p)) - terrain.elevation(p[0], p[1])
        }
        (None, None) => 0.0,
    }
}

/// Appends the wall layer of a body: along every wall, points half a spacing into the water
/// (to the left of a loop's segments, where the water is; on both sides of a thin chain),
/// one every Δx of arc length, kept where the body has water, clear of every wall and of
/// each other. Lattice particles of this body (from `first` on) closer than the layer spacing
/// to a layer point are dropped.
fn wall_layer(
    spec: &FluidSpec,
    dx: f64,
    terrain: &Terrain,
    walls: &Walls,
    out: &mut Particles,
    first: usize,
) {
    let mut points: Vec<[f64; 2]> = Vec::new();
    for w in walls.walls() {
        let n = w.points.len();
        let segs = if w.closed { n } else { n - 1 };
        let sides: &[f64] = if w.closed { &[1.0] } else { &[1.0, -1.0] };
        let perimeter: f64 = (0..segs)
            .map(|k| {
                let (a, b) = (w.points[k], w.points[(k + 1) % n]);
                (b[0] - a[0]).hypot(b[1] - a[1])
            })
            .sum();
        let count = (perimeter / dx).round().max(1.0) as usize;
        let step = perimeter / count as f64;
        // Walk the wall by arc length, a point at the middle of every step.
        let (mut seg, mut walked) = (0usize, 0.0f64);
        for k in 0..count {
            let s = (k as f64 + 0.5) * step;
            loop {
                let (a, b) = (w.points[seg], w.points[(seg + 1) % n]);
                let len = (b[0] - a[0]).hypot(b[1] - a[1]);
                if s <= walked + len || seg + 1 == segs {
                    let t = ((s - walked) / len).clamp(0.0, 1.0);
                    let (ux, uy) = ((b[0] - a[0]) / len, (b[1] - a[1]) / len);
                    let at = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                    for &side in sides {
                        let o = side * LAYER_OFFSET * dx;
                        points.push([at[0] - o * uy, at[1] + o * ux]);
                    }
                    break;
                }
                walked += len;
                seg += 1;
            }
        }
    }
    // Keep the points in the body's water and clear of the walls, then thin them on a grid.
    let cell = LAYER_SPACING * dx;
    let mut grid: std::collections::HashMap<(i64, i64), Vec<[f64; 2]>> = Default::default();
    let key = |q: [f64; 2]| ((q[0] / cell).floor() as i64, (q[1] / cell).floor() as i64);
    let near = |grid: &std::collections::HashMap<(i64, i64), Vec<[f64; 2]>>, q: [f64; 2]| {
        let (i, j) = key(q);
        (i - 1..=i + 1).any(|a| {
            (j - 1..=j + 1).any(|b| {
                grid.get(&(a, b))
                    .is_some_and(|v| v.iter().any(|p| (p[0] - q[0]).hypot(p[1] - q[1]) < cell))
            })
        })
    };
    let mut kept = Vec::new();
    for q in points {
        if !inside(spec, 2, q) || !walls.admits(q, LAYER_CLEARANCE * dx) || near(&grid, q) {
            continue;
        }
        let d = depth_at(spec, terrain, q);
        if d <= 0.0 {
            continue;
        }
        grid.entry(key(q)).or_default().push(q);
        kept.push((q, d));
    }
    // Lattice particles of this body that crowd a layer particle make way for it.
    let crowd = CROWD * dx;
    let keep: Vec<bool> = (0..out.len())
        .map(|i| {
            let q = [out.x[i], out.y[i]];
            let (a, b) = key(q);
            i < first
                || !(a - 1..=a + 1).any(|u| {
                    (b - 1..=b + 1).any(|v| {
                        grid.get(&(u, v)).is_some_and(|ps| {
                            ps.iter().any(|p| (p[0] - q[0]).hypot(p[1] - q[1]) < crowd)
                        })
                    })
                })
        })
        .collect();
    if keep.iter().any(|k| !k) {
        out.retain(&keep);
        // Ids follow the push order; renumber after the removal.
        for (k, id) in out.id.iter_mut().enumerate() {
            *id = k as u32;
        }
    }
    for (q, d) in kept {
        out.push(q, spec.velocity, d * dx * dx, d);
    }
}

/// The lattice of a body's box: columns and rows, and their spacings (m). Hexagonal spacing
/// a with the same particle density as a square lattice of side dx: a² √3/2 = dx². Whole
/// cells tile the box exactly, so a rectangle's volume is exact, and the row count is even so
/// the lattice also tiles a periodic box.
fn lattice(min: [f64; 2], max: [f64; 2], dx: f64, dim: u8) -> ([usize; 2], [f64; 2]) {
    let a = if dim == 1 {
        dx
    } else {
        dx * (2.0 / 3f64.sqrt()).sqrt()
    };
    let n = [
        ((max[0] - min[0]) / a).round().max(1.0) as usize,
        (((max[1] - min[1]) / (0.5 * 3f64.sqrt() * a) / 2.0).round() * 2.0).max(1.0) as usize,
    ];
    let s = [
        (max[0] - min[0]) / n[0] as f64,
        (max[1] - min[1]) / n[1] as f64,
    ];
    (n, s)
}

/// C̄ = Σ_j A W(r_j, l) over a whole neighbourhood of the body's lattice (A its cell area, l
/// the kernel's support): what Σ_j A_j W_ij sums to inside the body, ≈ 1 to the lattice's
/// discretisation error. A cut-off neighbourhood sums to less.
pub fn full_coverage(spec: &FluidSpec, dx: f64, dim: u8, kernel: &crate::kernel::Kernel) -> f64 {
    let Some((min, max)) = bounds(spec) else {
        return 1.0;
    };
    let (_, s) = lattice(min, max, dx, dim);
    let l = kernel.support();
    if dim == 1 {
        let m = (l / s[0]).ceil() as i64 + 1;
        return (-m..=m)
            .map(|i| s[0] * kernel.w((i as f64 * s[0]).abs()))
            .sum();
    }
    let (mx, my) = ((l / s[0]).ceil() as i64 + 2, (l / s[1]).ceil() as i64 + 2);
    let mut c = 0.0;
    for j in -my..=my {
        for i in -mx..=mx {
            // Odd rows are shifted by half a column, as in [`fill`].
            let x = (i as f64 + 0.5 * (j.rem_euclid(2)) as f64) * s[0];
            let y = j as f64 * s[1];
            c += s[0] * s[1] * kernel.w(x.hypot(y));
        }
    }
    c
}

/// The body's bounding box (south-west and north-east corners, m); None for a body with
/// neither a rectangle nor a polygon.
pub fn bounds(spec: &FluidSpec) -> Option<([f64; 2], [f64; 2])> {
    match (&spec.rectangle, &spec.polygon) {
        (Some(r), _) => Some((r.min, r.max)),
        (None, Some(poly)) => Some(bbox(poly)),
        (None, None) => None,
    }
}

fn bbox(poly: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in poly {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(
        rect: Option<Rect>,
        polygon: Option<Vec<[f64; 2]>>,
        depth: Option<f64>,
        level: Option<f64>,
    ) -> FluidSpec {
        FluidSpec {
            rectangle: rect,
            polygon,
            depth,
            level,
            velocity: [0.0; 2],
            rest: None,
            hump: None,
        }
    }

    #[test]
    fn rectangle_volume_is_exact() {
        let mut p = Particles::default();
        let r = Rect {
            min: [0.0, 0.0],
            max: [2.0, 0.7],
        };
        let n = fill(
            &body(Some(r), None, Some(1.5), None),
            0.03,
            2,
            &Terrain::Flat(0.0),
            &mut p,
        );
        // a = 0.03 · 1.0746 = 0.03224 m: 62 columns, rows 0.02792 m apart: 25 → 26 rows.
        assert_eq!(n, 62 * 26);
        assert!((p.total_volume() - 1.5 * 2.0 * 0.7).abs() < 1e-12);
    }

    /// A 1 m deep column on [0, 2] × [0, 0.5] m.
    fn dam_column() -> FluidSpec {
        body(
            Some(Rect {
                min: [0.0, 0.0],
                max: [2.0, 0.5],
            }),
            None,
            Some(1.0),
            None,
        )
    }

    /// A 2 m × 0.5 m body, periodic across y, dry beyond x = 2 and another body's water
    /// beyond x = 0: only the edge at x = 2 is graded. The volume stays exact (each child
    /// carries its share of its parent's cell), the cells near the edge are halved to the
    /// finest level, and the reference depths follow the target spacing.
    #[test]
    fn grading_halves_the_cells_at_the_dry_edge_only() {
        let dx = 0.05;
        let spec = dam_column();
        let others = |q: [f64; 2]| q[0] < 0.0;
        let grading = Grading {
            edges: DryEdges::default(),
            others: &others,
            period: [None, Some([0.0, 0.5])],
        };
        let flat = Terrain::Flat(0.0);
        let mut uniform = Particles::default();
        fill(&spec, dx, 2, &flat, &mut uniform);
        let mut p = Particles::default();
        let edges = edge_map(&spec, dx, 2, &flat, None, &grading);
        fill_between(
            &spec,
            dx,
            2,
            &flat,
            None,
            Some((grading.edges, &edges)),
            &mut p,
        );
        assert!(
            (p.total_volume() - 1.0).abs() < 1e-12,
            "{}",
            p.total_volume()
        );
        let band = DryEdges::default().reach(dx);
        for i in 0..p.len() {
            let (x, y, area) = (p.x[i], p.y[i], p.vol[i]);
            // A lattice cell holds dx² of water; the finest a sixteenth of it.
            let level = (dx * dx / area).log(4.0).round() as i32;
            assert!((0..=2).contains(&level), "({x}, {y}): area {area}");
            if x < 2.0 - band - dx {
                assert_eq!(level, 0, "({x}, {y}) is a band from the edge");
                assert_eq!(p.depth0[i], 1.0);
            }
            if x > 2.0 - 0.2 * band {
                assert_eq!(level, 2, "({x}, {y}) is at the edge");
            }
            // The reference depth follows the target spacing, (d / band)² within the band.
            let target = ((2.0 - x) / band).clamp(0.25, 1.0);
            assert!(
                (p.depth0[i] - target * target).abs() < 0.03,
                "({x}, {y}): {} against {}",
                p.depth0[i],
                target * target
            );
        }
        // The band at x = 2 adds particles; the y seams and the contact at x = 0 add none.
        let near_edge = |q: &Particles| (0..q.len()).filter(|&i| q.x[i] > 2.0 - band).count();
        assert!(near_edge(&p) > 4 * near_edge(&uniform));
        assert_eq!(
            (0..p.len()).filter(|&i| p.x[i] < 2.0 - band - dx).count(),
            (0..uniform.len())
                .filter(|&i| uniform.x[i] < 2.0 - band - dx)
                .count()
        );
    }

    /// The same body in a walled channel (walls at x = 0, y = 0, y = 0.5; dry bed on to
    /// x = 4): the walls are not dry edges, so only the cells towards x = 2 are halved, and
    /// every particle keeps its clearance from the walls.
    #[test]
    fn grading_leaves_the_walls_alone() {
        use crate::world::outline::Wall;
        let dx = 0.05;
        let walls = Walls::new(vec![Wall {
            points: vec![[0.0, 0.0], [4.0, 0.0], [4.0, 0.5], [0.0, 0.5]],
            closed: true,
        }]);
        let spec = dam_column();
        let nobody = |_: [f64; 2]| false;
        let grading = Grading {
            edges: DryEdges::default(),
            others: &nobody,
            period: [None, None],
        };
        let flat = Terrain::Flat(0.0);
        let edges = edge_map(&spec, dx, 2, &flat, Some(&walls), &grading);
        // The edge runs across the channel at x = 2, and nowhere else.
        for (x, y) in [(1.9, 0.25), (1.95, 0.1), (1.95, 0.4)] {
            let d = edges.distance([x, y]);
            assert!((d - (2.0 - x)).abs() < dx / 4.0, "({x}, {y}): {d}");
        }
        for (x, y) in [(1.2, 0.02), (1.2, 0.48), (0.02, 0.25)] {
            assert_eq!(
                edges.distance([x, y]),
                edges.distance([0.5, 0.25]),
                "({x}, {y})"
            );
        }
        let mut p = Particles::default();
        fill_between(
            &spec,
            dx,
            2,
            &flat,
            Some(&walls),
            Some((grading.edges, &edges)),
            &mut p,
        );
        let band = grading.edges.reach(dx);
        let mut fine = 0;
        for i in 0..p.len() {
            let q = [p.x[i], p.y[i]];
            assert!(walls.admits(q, 0.45 * dx), "{q:?} is too near a wall");
            if q[0] < 2.0 - band - dx {
                assert!(p.vol[i] > 0.9 * dx * dx, "{q:?}: {}", p.vol[i]);
            }
            if p.vol[i] < 0.1 * dx * dx {
                fine += 1;
                assert!(q[0] > 2.0 - 0.5 * band, "{q:?}");
            }
        }
        assert!(fine > 100, "{fine} particles at the finest level");
    }

    #[test]
    fn level_fills_only_below_the_surface() {
        // Bed rising from 0 to 2 m across x in [0, 2]; level 1 m wets x < 1, volume 0.5 m³/m.
        let t = Terrain::Plane {
            z0: 0.0,
            slope: [1.0, 0.0],
        };
        let mut p = Particles::default();
        let r = Rect {
            min: [0.0, 0.0],
            max: [2.0, 1.0],
        };
        fill(&body(Some(r), None, None, Some(1.0)), 0.01, 2, &t, &mut p);
        assert!(p.x.iter().all(|&x| x < 1.0));
        // Midpoint rule on a linear depth: exact.
        assert!((p.total_volume() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn polygon_keeps_points_inside() {
        let tri = vec![[0.0f64, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let mut p = Particles::default();
        fill(
            &body(None, Some(tri), Some(1.0), None),
            0.01,
            2,
            &Terrain::Flat(0.0),
            &mut p,
        );
        assert!(p.x.iter().zip(&p.y).all(|(x, y)| x + y < 1.0 + 1e-12));
        // Area 0.5 m² within one row of cells along the hypotenuse.
        assert!((p.total_volume() - 0.5).abs() < 0.01);
    }
}
