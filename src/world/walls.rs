//! Walls: the boundaries of arbitrary domains (design.md §4), as parry2d polylines.
//!
//! A wall is a closed loop (the domain's outline, an island, an obstacle) or an open chain
//! (a thin wall). Loops are stored with a normalised winding: the outline counter-clockwise,
//! islands clockwise, so that the fluid is always on the left of each segment. parry's
//! `PolylineFlags::ORIENTED` then answers "is this point in the fluid?" with pseudo-normals,
//! and its BVH-pruned nearest-point query with a maximum distance serves particles near a
//! wall. A coarse raster of the cells near walls (`set_reach`) answers first for the many
//! particles far from every wall, without touching the BVH, and lists for each cell near a
//! wall the segments that may be within reach, which the per-step segment queries walk
//! instead of the BVH. Chains have no inside; a particle's normal is the direction from the
//! nearest point to it.

use crate::error::{Error, Result};
pub use crate::geometry::signed_area;
use crate::geometry::{segment_distance, xy};
use crate::world::outline::{Crossing, Interior, Wall, clean, crossings, find_crossing};
use crate::world::region::{self, Contact, Repair};
use parry2d_f64::math::Vector;
use parry2d_f64::query::{PointQuery, PointQueryWithLocation, Ray, RayCast};
use parry2d_f64::shape::{Polyline, PolylineFlags};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `[[wall]]` in a scene: exactly one of `loop`, `chain` or `file`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// A closed loop of vertices [x, y] (m), not repeating the first.
    #[serde(default, rename = "loop")]
    pub loop_: Option<Vec<[f64; 2]>>,
    /// An open chain of vertices: a thin wall, water on both sides.
    #[serde(default)]
    pub chain: Option<Vec<[f64; 2]>>,
    /// A file of rings (`{"rings": [...], "interior_is": "land ..."}`) or GeoJSON (Polygon,
    /// MultiPolygon, LineString, Feature, FeatureCollection), relative to the scene.
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// What a loop encloses. Default: water for `loop`; for files, what the file says
    /// (`interior_is`), else water.
    #[serde(default)]
    pub interior: Option<Interior>,
    /// Added to every vertex (m).
    #[serde(default)]
    pub offset: [f64; 2],
    /// Vertices are multiplied by this before the offset.
    #[serde(default = "one")]
    pub scale: f64,
    /// For GeoJSON and Shapefiles: only the features whose attributes have these values
    /// (`filter = { type = "building" }`; a list accepts any of its values).
    #[serde(default)]
    pub filter: Option<Filter>,
}

/// An attribute filter: property name → the value (or list of values) a feature must have.
pub type Filter = std::collections::BTreeMap<String, serde_json::Value>;

fn one() -> f64 {
    1.0
}

/// The nearest wall point seen from a particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallHit {
    /// Distance to the wall (m), ≥ 0.
    pub d: f64,
    /// Unit normal pointing into the fluid, at the particle's side.
    pub n: [f64; 2],
    /// The nearest point on the wall (m).
    pub point: [f64; 2],
    /// True when the particle is on the land side of a loop (it leaked).
    pub outside: bool,
}

/// All walls of a scene, ready for queries.
pub struct Walls {
    walls: Vec<Wall>,
    loops: Option<Polyline>,
    chains: Option<Polyline>,
    segments: usize,
    /// Near-wall masks, finest first: each answers for radii up to 3/4 of its cell.
    near: Vec<NearMask>,
    /// Every segment, loops' then chains', each in the order its polyline's BVH yields its
    /// leaves: the masks' lists hold these ranks, so a list walked in order meets its
    /// segments in the order a BVH query would, and every result is the BVH's bit for bit.
    by_rank: Vec<Ranked>,
    /// What was repaired to build these walls, if their loops touched, overlapped or crossed.
    repair: Option<Repair>,
    /// Per loop segment: a distance within which no wall lies on its land side (beyond its
    /// line), from [`Walls::set_sight`]; empty before.
    land_clear: Vec<f64>,
    /// The farthest a particle's sums look past it (m), from [`Walls::set_sight`]; 0 before.
    sight: f64,
}

/// A coarse raster over the walls that answers "is any wall within r of p?" with one lookup
/// for the many particles far from every wall, and for the particles near one lists the
/// segments that may be within r, so that their queries need not walk the BVH. The BVH alone
/// was not enough far from walls: the boxes of a long curved wall's subtrees cover the water
/// they enclose, so a query from inside a 10⁴-segment circle descended the tree for every
/// particle (+20 % a step at 10⁵ particles). Near walls the lists replace the tree's descent,
/// which was the largest item of what the Faroe coast added to a step at Δx = 250 m.
#[derive(Debug, Clone)]
struct NearMask {
    origin: [f64; 2],
    cell: f64,
    dims: [usize; 2],
    /// Where each cell's list starts in `ids` (one more entry than cells); an empty list is
    /// a cell far from every wall.
    start: Vec<u32>,
    /// Per cell, the segments that marked it, as their ranks in [`Walls::by_rank`]
    /// (ascending, so a list is walked in the order the BVH yields its leaves).
    ids: Vec<u32>,
}

impl NearMask {
    /// Marks every cell a segment passes within one cell of, and lists each segment in the
    /// cells it marks by its index in `segs` (the walls' [`Walls::by_rank`]); `cell` is 4/3
    /// of the largest radius [`NearMask::far`] answers for.
    fn new(segs: &[Ranked], reach: f64) -> Option<NearMask> {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in segs.iter().flat_map(|s| [s.a, s.b]) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if !(reach > 0.0 && lo[0].is_finite()) {
            return None;
        }
        // Samples every cell/2 along a segment leave every point of it within cell/4 of a
        // sample; with the one-cell dilation, a cell a segment did not mark is then at least
        // 3/4 of a cell from it: a cell's list holds every segment within 3/4 of a cell of
        // any point in it.
        let mut cell = reach / 0.75;
        let span = [hi[0] - lo[0] + 4.0 * cell, hi[1] - lo[1] + 4.0 * cell];
        while (span[0] / cell).ceil() * (span[1] / cell).ceil() > 4e6 {
            cell *= 2.0;
        }
        let origin = [lo[0] - 2.0 * cell, lo[1] - 2.0 * cell];
        let dims = [
            ((hi[0] - origin[0]) / cell).ceil() as usize + 3,
            ((hi[1] - origin[1]) / cell).ceil() as usize + 3,
        ];
        // (cell, rank) pairs, sorted into the lists.
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        let mut marked = Vec::new();
        for (rank, &Ranked { a, b, .. }) in segs.iter().enumerate() {
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let steps = (2.0 * len / cell).ceil().max(1.0) as usize;
            marked.clear();
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                let i = ((a[0] + t * (b[0] - a[0]) - origin[0]) / cell) as usize;
                let j = ((a[1] + t * (b[1] - a[1]) - origin[1]) / cell) as usize;
                for jj in j - 1..=j + 1 {
                    marked.extend((i - 1..=i + 1).map(|ii| (jj * dims[0] + ii) as u32));
                }
            }
            // Consecutive samples mark the same cells: each once.
            marked.sort_unstable();
            marked.dedup();
            pairs.extend(marked.iter().map(|&c| (c, rank as u32)));
        }
        pairs.sort_unstable();
        let cells = dims[0] * dims[1];
        let mut start = vec![0u32; cells + 1];
        for &(c, _) in &pairs {
            start[c as usize + 1] += 1;
        }
        for c in 0..cells {
            start[c + 1] += start[c];
        }
        Some(NearMask {
            origin,
            cell,
            dims,
            start,
            ids: pairs.into_iter().map(|(_, r)| r).collect(),
        })
    }

    /// The ranks of the segments that may lie within `r` ≤ 3/4 of a cell of `p` (empty when
    /// none does for certain).
    #[inline]
    fn list(&self, p: [f64; 2]) -> &[u32] {
        let fx = (p[0] - self.origin[0]) / self.cell;
        let fy = (p[1] - self.origin[1]) / self.cell;
        if !(fx >= 0.0 && fy >= 0.0) {
            return &[];
        }
        let (i, j) = (fx as usize, fy as usize);
        if i >= self.dims[0] || j >= self.dims[1] {
            return &[];
        }
        let c = j * self.dims[0] + i;
        &self.ids[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// True when no wall is within `r` of `p` for certain; false when one may be.
    #[inline]
    fn far(&self, p: [f64; 2], r: f64) -> bool {
        r <= 0.75 * self.cell && self.list(p).is_empty()
    }
}

/// A wall segment by its rank: where it is and which polyline holds it.
#[derive(Debug, Clone, Copy)]
struct Ranked {
    a: [f64; 2],
    b: [f64; 2],
    /// Its bounding box, [x_min, y_min, x_max, y_max].
    bounds: [f64; 4],
    /// Its index in its polyline.
    seg: u32,
    /// In `loops` (else in `chains`).
    closed: bool,
}

impl Ranked {
    /// False when the segment is certainly farther than `r` from `p`: its box misses the
    /// query box (widened by a part in 10⁹ against the rounding of p ± r). A mask's list
    /// holds the segments within a cell or two, several times the query's radius on a coast
    /// of many short segments, and this is four comparisons where a distance is a square root.
    #[inline]
    fn may_meet(&self, p: [f64; 2], r: f64) -> bool {
        let m = r + 1e-9 * (r + p[0].abs() + p[1].abs());
        let [x0, y0, x1, y1] = self.bounds;
        x0 <= p[0] + m && x1 >= p[0] - m && y0 <= p[1] + m && y1 >= p[1] - m
    }
}

impl std::fmt::Debug for Walls {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Walls({} walls, {} segments)",
            self.walls.len(),
            self.segments
        )
    }
}

impl Walls {
    /// Builds walls from already cleaned loops and chains (see [`clean`]).
    pub fn new(walls: Vec<Wall>) -> Walls {
        let build = |closed: bool| {
            let mut verts = Vec::new();
            let mut idx = Vec::new();
            for w in walls.iter().filter(|w| w.closed == closed) {
                let base = verts.len() as u32;
                let n = w.points.len() as u32;
                verts.extend(w.points.iter().map(|p| Vector::new(p[0], p[1])));
                let segs = if closed { n } else { n - 1 };
                for k in 0..segs {
                    idx.push([base + k, base + (k + 1) % n]);
                }
            }
            (!idx.is_empty()).then(|| {
                let flags = if closed {
                    PolylineFlags::ORIENTED
                } else {
                    PolylineFlags::empty()
                };
                Polyline::with_flags(verts, Some(idx), flags)
            })
        };
        let (loops, chains) = (build(true), build(false));
        let segments = loops.as_ref().map_or(0, |p| p.num_segments())
            + chains.as_ref().map_or(0, |p| p.num_segments());
        let mut by_rank = Vec::with_capacity(segments);
        for (pl, closed) in [(&loops, true), (&chains, false)] {
            let Some(pl) = pl else { continue };
            by_rank.extend(pl.bvh().leaves(|_| true).map(|seg| {
                let s = pl.segment(seg);
                Ranked {
                    a: [s.a.x, s.a.y],
                    b: [s.b.x, s.b.y],
                    bounds: [
                        s.a.x.min(s.b.x),
                        s.a.y.min(s.b.y),
                        s.a.x.max(s.b.x),
                        s.a.y.max(s.b.y),
                    ],
                    seg,
                    closed,
                }
            }));
        }
        debug_assert_eq!(by_rank.len(), segments, "a BVH leaf per segment");
        Walls {
            walls,
            loops,
            chains,
            segments,
            near: Vec::new(),
            by_rank,
            repair: None,
            land_clear: Vec::new(),
            sight: 0.0,
        }
    }

    /// Heap bytes of what these walls add to parry's polylines: the ranked segments, the
    /// near masks and their lists, the land-side clearances.
    pub fn heap_bytes(&self) -> usize {
        let masks: usize = self
            .near
            .iter()
            .map(|m| std::mem::size_of::<u32>() * (m.start.len() + m.ids.len()))
            .sum();
        masks
            + self.by_rank.len() * std::mem::size_of::<Ranked>()
            + self.land_clear.len() * std::mem::size_of::<f64>()
    }

    /// What was repaired to build these walls (`world::region`), if anything.
    pub fn repair(&self) -> Option<&Repair> {
        self.repair.as_ref()
    }

    /// Prepares the fast "no wall near" test for queries of radius up to `reach` (m): the
    /// largest support a particle can have. Queries of larger radius still work, through the
    /// BVH alone.
    pub fn set_reach(&mut self, reach: f64) {
        self.set_reaches(&[reach]);
    }

    /// [`Walls::set_reach`] with a mask for each radius in `reaches`: a query is answered by
    /// the finest mask made for its radius. A mask made only for the largest support marks a
    /// band of about four of its cells round every wall, so with adaptive supports up to 4 l₀
    /// the water within 16 l₀ of a coast looked near it (and built wall views every step);
    /// the typical support's mask keeps that band to a few supports.
    pub fn set_reaches(&mut self, reaches: &[f64]) {
        let mut r: Vec<f64> = reaches.to_vec();
        r.sort_by(f64::total_cmp);
        r.dedup();
        self.near = r
            .into_iter()
            .filter_map(|reach| NearMask::new(&self.by_rank, reach))
            .collect();
    }

    /// The mask that answers for radius `r`: the finest made for it.
    #[inline]
    fn mask_for(&self, r: f64) -> Option<&NearMask> {
        self.near.iter().find(|m| r <= 0.75 * m.cell)
    }

    #[inline]
    fn far(&self, p: [f64; 2], r: f64) -> bool {
        self.mask_for(r).is_some_and(|m| m.far(p, r))
    }

    /// False only when no wall is within `r` of `p` for certain (the near mask's answer);
    /// true when one may be.
    #[inline]
    pub fn may_be_near(&self, p: [f64; 2], r: f64) -> bool {
        !self.far(p, r)
    }

    /// Prepares [`Walls::for_each_segment_near`]'s `may_hide`: `sight` (m) is the farthest a
    /// particle's sums look (the largest support, with the sweeps' margin). A loop segment
    /// seen from p cannot hide water from it when no wall lies on the segment's land side
    /// within sight + d of the segment (d its distance from p): that side of its line is then
    /// land throughout p's sight, wall-free and joined to the land just behind the segment,
    /// and no particle stands on land, so the line of sight from p to a neighbour never crosses
    /// the line and the segment's blocking ([`crate::step::boundary::WallView::visibility`]) is
    /// exactly 0. Along a convex coast or inside a round lake that holds for every segment:
    /// the views then test none of them. Not for periodic domains, where a neighbour's image
    /// may stand beyond a wall.
    pub fn set_sight(&mut self, sight: f64) {
        self.sight = sight;
        let Some(pl) = &self.loops else { return };
        // The test asks for clearance up to sight + d with d below the largest query radius
        // (a support and the visibility's fade, < 1.7 sight); searching to 3 sight covers it,
        // and a clearance found to be at least that is stored as that.
        let cap = 3.0 * sight;
        let tol = 1e-9 * (1.0 + sight);
        let segs = |c: &Polyline, k: u32| {
            let s = c.segment(k);
            [[s.a.x, s.a.y], [s.b.x, s.b.y]]
        };
        let n = pl.num_segments() as u32;
        let others: Vec<&Polyline> = [&self.loops, &self.chains].into_iter().flatten().collect();
        self.land_clear = (0..n)
            .into_par_iter()
            .map(|k| {
                let [a, b] = segs(pl, k);
                let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
                let len = ux.hypot(uy);
                if len == 0.0 {
                    return 0.0;
                }
                // The fluid is on the left: n = (−u_y, u_x)/|u|, the land side is side < 0.
                let side = |p: [f64; 2]| ((p[0] - a[0]) * -uy + (p[1] - a[1]) * ux) / len;
                let lo = Vector::new(a[0].min(b[0]) - cap, a[1].min(b[1]) - cap);
                let hi = Vector::new(a[0].max(b[0]) + cap, a[1].max(b[1]) + cap);
                let aabb = parry2d_f64::bounding_volume::Aabb::new(lo, hi);
                let mut clear = cap;
                for (m, c) in others.iter().enumerate() {
                    for t in c.bvh().intersect_aabb(&aabb) {
                        if m == 0 && t == k {
                            continue;
                        }
                        let [p, q] = segs(c, t);
                        let (sp, sq) = (side(p), side(q));
                        if sp > -tol && sq > -tol {
                            continue;
                        }
                        // The part of t at side <= −tol.
                        let cut = |p: [f64; 2], q: [f64; 2], sp: f64, sq: f64| {
                            let f = (sp + tol) / (sp - sq);
                            [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])]
                        };
                        let (p, q) = if sp > -tol {
                            (cut(p, q, sp, sq), q)
                        } else if sq > -tol {
                            (p, cut(q, p, sq, sp))
                        } else {
                            (p, q)
                        };
                        // Disjoint (s lies on side 0): the nearest of the four end distances.
                        let d = segment_distance(p, a, b)
                            .min(segment_distance(q, a, b))
                            .min(segment_distance(a, p, q))
                            .min(segment_distance(b, p, q));
                        clear = clear.min(d);
                    }
                }
                clear
            })
            .collect();
    }

    /// Reads every `[[wall]]` of a scene; `base` is the scene's folder and `scene` its path.
    /// `extra` are walls already built and cleaned (those from the terrain and the inlets),
    /// checked for crossings together with the scene's own. A crossing is reported against
    /// the file and the vertices as written, so that the user can find them.
    pub fn from_specs(
        specs: &[WallSpec],
        extra: Vec<Wall>,
        base: &Path,
        scene: &Path,
    ) -> Result<Walls> {
        let extra = extra
            .into_iter()
            .map(|w| (w, "[terrain_walls] or [[inflow]]"))
            .collect();
        Walls::from_specs_and(specs, extra, base, scene, false)
    }

    /// Like [`Walls::from_specs`], each extra wall with the place in the scene it came from
    /// (`[terrain_walls]`, `[terrain] nodata`, `[[inflow]]`), which a crossing error names.
    ///
    /// Loops that touch, overlap or cross (their own or each other's segments) are combined
    /// into the water region they mean (`world::region`) and the repair is reported
    /// ([`Walls::repair`]). With `strict`, a contact involving a `[[wall]]` of the scene is
    /// refused instead, naming the two segments; walls the program generated (from the
    /// terrain, NODATA cells, inlets) are always repaired, never refused.
    pub fn from_specs_and(
        specs: &[WallSpec],
        extra: Vec<(Wall, &str)>,
        base: &Path,
        scene: &Path,
        strict: bool,
    ) -> Result<Walls> {
        let mut origins: Vec<Origin> = extra
            .iter()
            .map(|(w, place)| Origin {
                file: scene.to_path_buf(),
                place: (*place).into(),
                written: Vec::new(),
                interior: if signed_area(&w.points) >= 0.0 {
                    Interior::Water
                } else {
                    Interior::Land
                },
                generated: true,
            })
            .collect();
        let mut walls: Vec<Wall> = extra.into_iter().map(|(w, _)| w).collect();
        for (k, s) in specs.iter().enumerate() {
            let spec_place = format!("[[wall]] number {}", k + 1);
            let raw = read_spec(s, base, scene, &spec_place)?;
            for (r, (pts, closed, interior)) in raw.into_iter().enumerate() {
                let pts: Vec<[f64; 2]> = pts
                    .iter()
                    .map(|p| [p[0] * s.scale + s.offset[0], p[1] * s.scale + s.offset[1]])
                    .collect();
                // A file may hold many rings and lines: name the one at fault, counted in the
                // file's order.
                let (file, place) = match &s.file {
                    Some(f) => (
                        base.join(f),
                        format!(
                            "{} {} (read by {spec_place})",
                            if closed { "ring" } else { "line" },
                            r + 1
                        ),
                    ),
                    None => (scene.to_path_buf(), spec_place.clone()),
                };
                walls.push(clean(&pts, closed, interior).map_err(|m| {
                    Error::input(
                        &file,
                        &place,
                        m,
                        "a loop needs 3 or more vertices not all on one line, a chain 2 or more distinct vertices; fix or drop the offending vertices",
                    )
                })?);
                origins.push(Origin {
                    file,
                    place,
                    written: pts,
                    interior,
                    generated: false,
                });
            }
        }
        let contacts = crossings(&walls, MAX_CONTACTS);
        if contacts.is_empty() {
            return Ok(Walls::new(walls));
        }
        if strict
            && let Some(&c) = contacts
                .iter()
                .find(|c| !(origins[c.a.0].generated && origins[c.b.0].generated))
        {
            return Err(crossing_error(&walls, &origins, c));
        }
        let interior: Vec<Interior> = origins.iter().map(|o| o.interior).collect();
        let label: Vec<String> = origins
            .iter()
            .map(|o| {
                if o.generated || o.file == scene {
                    o.place.clone()
                } else {
                    format!("{} of {}", o.place, o.file.display())
                }
            })
            .collect();
        let contacts: Vec<Contact> = contacts
            .iter()
            .map(|c| Contact {
                walls: (c.a.0, c.b.0),
                at: c.point,
            })
            .collect();
        let (repaired, report) =
            region::repair(&walls, &interior, &label, &contacts).map_err(|m| {
                Error::input(
                    scene,
                    "[[wall]]",
                    m,
                    "split the thin walls (chains) where they cross, or make one of them a loop",
                )
            })?;
        if let Some(c) = crossings(&repaired, MAX_CONTACTS)
            .into_iter()
            .find(|c| !region::is_end_joint(&repaired, (c.a.0, c.b.0), c.point))
        {
            let (a, b) = (&repaired[c.a.0], &repaired[c.b.0]);
            return Err(Error::input(
                scene,
                "[[wall]]",
                format!(
                    "the walls still cross at {} after merging the loops ({} and {})",
                    xy(c.point),
                    if a.closed { "a loop" } else { "a chain" },
                    if b.closed { "a loop" } else { "a chain" }
                ),
                "this is a bug in the repair: please report the scene; `[walls] strict = true` shows the first crossing as written",
            ));
        }
        let mut w = Walls::new(repaired);
        w.repair = Some(report);
        Ok(w)
    }

    /// The walls simplified by Douglas–Peucker to `tol` (m): detail far below the kernel's
    /// support changes no sum, but a wall resolved a thousand times finer than the spacing
    /// (a 10⁴-segment curve) puts hundreds of segments in every support near it. Loops keep at
    /// least three vertices. If simplifying would make two walls cross (walls closer than
    /// `tol`), the walls are kept as they are.
    pub fn simplified(&self, tol: f64) -> Walls {
        use crate::geometry::{simplify_chain, simplify_ring};
        let walls: Vec<Wall> = self
            .walls
            .iter()
            .map(|w| {
                let points = if w.closed {
                    let s = simplify_ring(&w.points, tol);
                    if s.len() >= 3 { s } else { w.points.clone() }
                } else {
                    simplify_chain(&w.points, tol)
                };
                Wall {
                    points,
                    closed: w.closed,
                }
            })
            .collect();
        let fewer: usize = walls.iter().map(|w| w.points.len()).sum::<usize>();
        let before: usize = self.walls.iter().map(|w| w.points.len()).sum::<usize>();
        let mut out = if fewer == before || find_crossing(&walls).is_some() {
            Walls::new(self.walls.clone())
        } else {
            Walls::new(walls)
        };
        out.repair = self.repair.clone();
        out
    }

    /// The cleaned walls.
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    /// Number of segments.
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// True when there are no walls.
    pub fn is_empty(&self) -> bool {
        self.segments == 0
    }

    /// The nearest wall within `max_dist` (m) of `p`, or `None`: the BVH-pruned query, so a
    /// particle far from every wall costs a few box tests.
    pub fn nearest(&self, p: [f64; 2], max_dist: f64) -> Option<WallHit> {
        if self.far(p, max_dist) {
            return None;
        }
        let q = Vector::new(p[0], p[1]);
        let mut best: Option<WallHit> = None;
        if let Some(pl) = &self.loops
            && let Some((proj, (seg, _))) =
                pl.project_local_point_and_get_location_with_max_dist(q, false, max_dist)
        {
            let d = (q - proj.point).length();
            let outside = !proj.is_inside;
            let n = if d > 1e-12 * (1.0 + q.length()) {
                let v = (q - proj.point) / d;
                if outside { -v } else { v }
            } else {
                // On the wall: the left normal of the segment points into the fluid.
                let s = pl.segment(seg);
                let t = (s.b - s.a).normalize_or_zero();
                Vector::new(-t.y, t.x)
            };
            best = Some(WallHit {
                d,
                n: [n.x, n.y],
                point: [proj.point.x, proj.point.y],
                outside,
            });
        }
        if let Some(pl) = &self.chains {
            let lim = best.map_or(max_dist, |b| b.d.min(max_dist));
            if let Some(proj) = pl.project_local_point_with_max_dist(q, false, lim) {
                let d = (q - proj.point).length();
                if best.is_none_or(|b| d < b.d) {
                    let v = if d > 0.0 {
                        (q - proj.point) / d
                    } else {
                        Vector::new(0.0, 1.0)
                    };
                    best = Some(WallHit {
                        d,
                        n: [v.x, v.y],
                        point: [proj.point.x, proj.point.y],
                        outside: false,
                    });
                }
            }
        }
        best
    }

    /// True if some wall segment lies closer than `r` (m) to `p`: [`Walls::nearest`]'s answer
    /// to "is any wall that near", without finding which is nearest (the first segment
    /// within `r` of the mask's list, or of the BVH's box query, settles it).
    pub fn any_within(&self, p: [f64; 2], r: f64) -> bool {
        if let Some(m) = self.mask_for(r) {
            return m.list(p).iter().any(|&k| {
                let s = &self.by_rank[k as usize];
                s.may_meet(p, r) && segment_distance(p, s.a, s.b) < r
            });
        }
        let aabb = query_box(p, r);
        [&self.loops, &self.chains].into_iter().flatten().any(|pl| {
            pl.bvh().intersect_aabb(&aabb).any(|s| {
                let seg = pl.segment(s);
                segment_distance(p, [seg.a.x, seg.a.y], [seg.b.x, seg.b.y]) < r
            })
        })
    }

    /// The first wall crossed going straight from `a` to `b`: the fraction t ∈ [0, 1] of the
    /// way and the unit normal facing `a`'s side.
    pub fn crossing(&self, a: [f64; 2], b: [f64; 2]) -> Option<(f64, [f64; 2])> {
        let o = Vector::new(a[0], a[1]);
        let dir = Vector::new(b[0] - a[0], b[1] - a[1]);
        if dir.length_squared() == 0.0 {
            return None;
        }
        let ray = Ray::new(o, dir);
        let mut best: Option<(f64, [f64; 2])> = None;
        for pl in [&self.loops, &self.chains].into_iter().flatten() {
            if let Some(hit) = pl.cast_local_ray_and_get_normal(&ray, 1.0, false)
                && best.is_none_or(|(t, _)| hit.time_of_impact < t)
            {
                let mut n = hit.normal.normalize_or_zero();
                if n.dot(dir) > 0.0 {
                    n = -n;
                }
                best = Some((hit.time_of_impact, [n.x, n.y]));
            }
        }
        best
    }

    /// Calls `f(d, n, d_line, [a, b])` for every wall segment within `r` of `p`: its distance,
    /// its unit normal into the fluid (for a chain: from the nearest point towards `p`), the
    /// distance to the segment's line along that normal (differs from d past its ends, and is
    /// negative for a loop segment seen from its land side), its end points, and `may_hide`:
    /// false when the segment cannot hide water from `p` ([`Walls::set_sight`]). The
    /// candidates are the finest near mask's list for `p`'s cell where a mask answers for `r`
    /// (the common case: supports, the fade, the non-penetration test), else the segments
    /// whose BVH boxes meet the query box; either way in the BVH's order.
    pub fn for_each_segment_near(
        &self,
        p: [f64; 2],
        r: f64,
        mut f: impl FnMut(f64, [f64; 2], f64, [[f64; 2]; 2], bool),
    ) {
        let q = Vector::new(p[0], p[1]);
        let mut visit = |a: [f64; 2], b: [f64; 2], s: u32, closed: bool| {
            let (sa, sb) = (Vector::new(a[0], a[1]), Vector::new(b[0], b[1]));
            let ab = sb - sa;
            let t = ((q - sa).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
            let foot = sa + ab * t;
            let d = (q - foot).length();
            if d >= r {
                return;
            }
            let n = if closed {
                let t = ab.normalize_or_zero();
                Vector::new(-t.y, t.x)
            } else if d > 0.0 {
                (q - foot) / d
            } else {
                return;
            };
            let may_hide = !closed
                || self
                    .land_clear
                    .get(s as usize)
                    .is_none_or(|&c| c < self.sight + d);
            f(d, [n.x, n.y], (q - sa).dot(n), [a, b], may_hide);
        };
        if let Some(m) = self.mask_for(r) {
            for &k in m.list(p) {
                let s = &self.by_rank[k as usize];
                if s.may_meet(p, r) {
                    visit(s.a, s.b, s.seg, s.closed);
                }
            }
            return;
        }
        let aabb = query_box(p, r);
        for (pl, closed) in [(&self.loops, true), (&self.chains, false)] {
            let Some(pl) = pl else { continue };
            for s in pl.bvh().intersect_aabb(&aabb) {
                let seg = pl.segment(s);
                visit([seg.a.x, seg.a.y], [seg.b.x, seg.b.y], s, closed);
            }
        }
    }

    /// True when a particle may start at `p`: in the water and at least `clearance` (m) from
    /// every wall, outside the walls' non-penetration layer.
    pub fn admits(&self, p: [f64; 2], clearance: f64) -> bool {
        self.contains(p) && self.nearest(p, clearance).is_none()
    }

    /// True when `p` is in the water: inside the outline (if any) and outside every island.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        match &self.loops {
            None => true,
            Some(pl) => {
                pl.project_local_point(Vector::new(p[0], p[1]), false)
                    .is_inside
            }
        }
    }
}

/// Where a wall of a scene came from: its file, the place in it, and its vertices as written
/// (after scale and offset; empty for walls built from the terrain).
struct Origin {
    file: PathBuf,
    place: String,
    written: Vec<[f64; 2]>,
    /// What the loop encloses as written (chains: water, unused).
    interior: Interior,
    /// Made by the program (terrain, NODATA, inlets), not written by the user.
    generated: bool,
}

/// Contacts collected at most for a repair: enough to group every touching pair of a file of
/// thousands of rings.
const MAX_CONTACTS: usize = 1_000_000;

/// The error for two crossing segments: named by the file and place of the first wall, with
/// vertex numbers as written. Cleaning only drops vertices and may reverse a loop, so every
/// cleaned vertex is one of the written ones, found by equality.
fn crossing_error(walls: &[Wall], origins: &[Origin], c: Crossing) -> Error {
    let ends = |w: usize, k: usize| {
        let p = &walls[w].points;
        let (a, b) = (p[k], p[(k + 1) % p.len()]);
        let number = |q: [f64; 2]| origins[w].written.iter().position(|&v| v == q);
        // A loop's closing segment runs from its last written vertex back to its first.
        let numbers: Vec<usize> = p.iter().filter_map(|&q| number(q)).collect();
        let first = numbers.iter().min().copied();
        let last = numbers.iter().max().copied();
        match (number(a), number(b)) {
            (Some(i), Some(j)) => {
                let closing = walls[w].closed && (Some(i.min(j)), Some(i.max(j))) == (first, last);
                let (i, j, a, b) = if (i <= j) != closing {
                    (i, j, a, b)
                } else {
                    (j, i, b, a)
                };
                (
                    (w, i),
                    format!("vertices {}-{}", i + 1, j + 1),
                    format!(
                        "the segment from vertex {} {} to vertex {} {}",
                        i + 1,
                        xy(a),
                        j + 1,
                        xy(b)
                    ),
                )
            }
            _ => (
                (w, k),
                format!("near {}", xy(a)),
                format!("the segment from {} to {}", xy(a), xy(b)),
            ),
        }
    };
    // The first wall first, and within a wall the segment written first.
    let (mut one, mut two) = (ends(c.a.0, c.a.1), ends(c.b.0, c.b.1));
    if two.0 < one.0 {
        std::mem::swap(&mut one, &mut two);
    }
    let (((wi, _), at_i, seg_i), ((wj, _), at_j, seg_j)) = (one, two);
    let at_j = match (
        at_i.starts_with("vertices "),
        at_j.strip_prefix("vertices "),
    ) {
        (true, Some(j)) => j.to_string(),
        _ => at_j,
    };
    let at = xy([
        (c.point[0] * 1e6).round() / 1e6,
        (c.point[1] * 1e6).round() / 1e6,
    ]);
    let (oi, oj) = (&origins[wi], &origins[wj]);
    if wi == wj {
        Error::input(
            &oi.file,
            format!("{}, {at_i} and {at_j}", oi.place),
            format!("the wall crosses itself: {seg_i} crosses {seg_j} at {at}"),
            "a wall must not cross itself: reorder the vertices so the outline goes round once (a figure-eight is two loops: give each its own [[wall]])",
        )
    } else {
        let other = if oi.file == oj.file {
            oj.place.clone()
        } else {
            format!("{} in {}", oj.place, oj.file.display())
        };
        Error::input(
            &oi.file,
            format!("{}, {at_i}", oi.place),
            format!("{seg_i} crosses {other}, {seg_j}, at {at}"),
            "walls must not cross each other: move one, or join the two into one loop",
        )
    }
}

type RawWall = (Vec<[f64; 2]>, bool, Interior);

fn read_spec(s: &WallSpec, base: &Path, scene: &Path, place: &str) -> Result<Vec<RawWall>> {
    let given = [s.loop_.is_some(), s.chain.is_some(), s.file.is_some()]
        .iter()
        .filter(|&&b| b)
        .count();
    if given != 1 {
        return Err(Error::input(
            scene,
            place,
            "give exactly one of `loop`, `chain` or `file`",
            "e.g. loop = [[0, 0], [4, 0], [4, 2], [0, 2]]",
        ));
    }
    if !(s.scale.is_finite() && s.scale > 0.0) {
        return Err(Error::input(
            scene,
            place,
            format!("scale = {} must be positive", s.scale),
            "use scale = 1",
        ));
    }
    if let Some(l) = &s.loop_ {
        return Ok(vec![(
            l.clone(),
            true,
            s.interior.unwrap_or(Interior::Water),
        )]);
    }
    if let Some(c) = &s.chain {
        return Ok(vec![(c.clone(), false, Interior::Water)]);
    }
    let path = base.join(s.file.as_ref().expect("one of three"));
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("shp"))
    {
        let raw = read_shapefile(&path, s.interior, s.filter.as_ref(), scene, place)?;
        return Ok(raw);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            // Named against the scene's `file` key: that is where the fix goes.
            Error::input(
                scene,
                format!("{place}, key file"),
                format!(
                    "wall file `{}` not found (tried {})",
                    s.file.as_ref().expect("one of three").display(),
                    crate::error::tried(&path).display()
                ),
                "check the `file` key: a relative path is resolved against the scene file's folder",
            )
        } else {
            Error::io(&path, e)
        }
    })?;
    let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        Error::input(
            &path,
            format!("line {}, column {}", e.line(), e.column()),
            format!("not valid JSON: {e}"),
            "fix the file",
        )
    })?;
    let raw = parse_wall_json(&json, s.interior, s.filter.as_ref()).map_err(|m| {
        Error::input(
            &path,
            "",
            m,
            "use a rings file or GeoJSON Polygon, MultiPolygon or LineString",
        )
    })?;
    if json.get("rings").is_none() {
        let named = json
            .get("crs")
            .and_then(|c| c.pointer("/properties/name"))
            .and_then(|n| n.as_str())
            .unwrap_or("");
        let geographic = ["CRS84", "4326", "4258", "4269"]
            .iter()
            .any(|code| named.contains(code));
        if geographic || (named.is_empty() && looks_like_degrees(&raw)) {
            return Err(degrees_error(&path, if geographic { named } else { "" }));
        }
    }
    Ok(raw)
}

/// True when every vertex is a plausible longitude/latitude and the whole file spans less
/// than 2 units: GeoJSON without a `crs` is WGS 84 degrees by its standard (RFC 7946), and a
/// wall file in metres smaller than 2 m is not a domain anyone simulates.
fn looks_like_degrees(raw: &[RawWall]) -> bool {
    let pts = || raw.iter().flat_map(|w| w.0.iter());
    let b = crate::geometry::bounds(pts().copied());
    pts().next().is_some()
        && b[0] >= -180.0
        && b[2] <= 180.0
        && b[1] >= -90.0
        && b[3] <= 90.0
        && b[2] - b[0] < 2.0
        && b[3] - b[1] < 2.0
}

fn degrees_error(path: &Path, crs: &str) -> Error {
    Error::input(
        path,
        if crs.is_empty() {
            String::new()
        } else {
            format!("crs {crs}")
        },
        "the coordinates are longitude and latitude in degrees; walls need projected metres",
        format!(
            "reproject the file to the UTM zone of the area, e.g. `ogr2ogr -t_srs EPSG:32629 out.{ext} {name}` (EPSG:326zz north of the equator, 327zz south; zz = floor((longitude + 180) / 6) + 1)",
            ext = path
                .extension()
                .and_then(|e| e.to_str())
                .unwrap_or("geojson"),
            name = path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("in.geojson"),
        ),
    )
}

/// Reads an ESRI Shapefile (`.shp` with its `.shx`, `.dbf` and, if present, `.prj`):
/// polygons become loops (outer rings enclose `interior`, holes the other), polylines chains.
fn read_shapefile(
    path: &Path,
    interior: Option<Interior>,
    filter: Option<&Filter>,
    scene: &Path,
    place: &str,
) -> Result<Vec<RawWall>> {
    if !path.exists() {
        return Err(Error::input(
            scene,
            format!("{place}, key file"),
            format!("wall file `{}` not found", path.display()),
            "check the `file` key: a relative path is resolved against the scene file's folder",
        ));
    }
    if let Ok(prj) = std::fs::read_to_string(path.with_extension("prj"))
        && prj.trim_start().starts_with("GEOGCS")
    {
        let name = prj.split('"').nth(1).unwrap_or("geographic").to_string();
        return Err(degrees_error(path, &name));
    }
    let bad = |m: String| {
        Error::input(
            path,
            "",
            m,
            "check the Shapefile with ogrinfo, or export it again",
        )
    };
    let mut reader = shapefile::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let inside = interior.unwrap_or(Interior::Water);
    let flip = inside.other();
    let mut out = Vec::new();
    let (mut read, mut kept) = (0usize, 0usize);
    for (k, item) in reader.iter_shapes_and_records().enumerate() {
        let (shape, record) = item.map_err(|e| bad(format!("feature {}: {e}", k + 1)))?;
        read += 1;
        if let Some(f) = filter {
            let props: serde_json::Map<String, serde_json::Value> = f
                .keys()
                .filter_map(|name| Some((name.clone(), field_json(record.get(name)?))))
                .collect();
            if !matches(Some(&props), Some(f)) {
                continue;
            }
        }
        kept += 1;
        let xy = |p: &shapefile::Point| [p.x, p.y];
        let rings = |rings: Vec<(bool, Vec<[f64; 2]>)>, out: &mut Vec<RawWall>| {
            for (outer, pts) in rings {
                out.push((pts, true, if outer { inside } else { flip }));
            }
        };
        use shapefile::{PolygonRing, Shape};
        match shape {
            Shape::NullShape => {}
            Shape::Polygon(p) => rings(
                p.rings()
                    .iter()
                    .map(|r| match r {
                        PolygonRing::Outer(v) => (true, v.iter().map(xy).collect()),
                        PolygonRing::Inner(v) => (false, v.iter().map(xy).collect()),
                    })
                    .collect(),
                &mut out,
            ),
            Shape::PolygonZ(p) => rings(
                p.rings()
                    .iter()
                    .map(|r| match r {
                        PolygonRing::Outer(v) => (true, v.iter().map(|q| [q.x, q.y]).collect()),
                        PolygonRing::Inner(v) => (false, v.iter().map(|q| [q.x, q.y]).collect()),
                    })
                    .collect(),
                &mut out,
            ),
            Shape::Polyline(l) => {
                for part in l.parts() {
                    out.push((part.iter().map(xy).collect(), false, Interior::Water));
                }
            }
            other => {
                return Err(bad(format!(
                    "feature {} is a {}, not a wall (polygons and polylines are)",
                    k + 1,
                    other.shapetype()
                )));
            }
        }
    }
    if filter.is_some() && kept == 0 {
        return Err(Error::input(
            scene,
            format!("{place}, key filter"),
            format!(
                "no feature of the {read} in `{}` matches the filter",
                path.display()
            ),
            "check the attribute names and values with ogrinfo -al -so",
        ));
    }
    Ok(out)
}

/// A dBase field as JSON, for the attribute filter.
fn field_json(v: &shapefile::dbase::FieldValue) -> serde_json::Value {
    use serde_json::Value as J;
    use shapefile::dbase::FieldValue as F;
    let num = |x: f64| serde_json::Number::from_f64(x).map_or(J::Null, J::Number);
    match v {
        F::Character(Some(s)) | F::Memo(s) => J::String(s.trim().to_string()),
        F::Numeric(Some(x)) | F::Double(x) | F::Currency(x) => num(*x),
        F::Float(Some(x)) => num(f64::from(*x)),
        F::Integer(i) => J::from(*i),
        F::Logical(Some(b)) => J::Bool(*b),
        _ => J::Null,
    }
}

/// Whether a feature's properties pass `filter`: every named property present and equal to
/// the value given (numbers compared as numbers, text trimmed), or to one of a list's.
fn matches(
    props: Option<&serde_json::Map<String, serde_json::Value>>,
    filter: Option<&Filter>,
) -> bool {
    fn one(v: &serde_json::Value, want: &serde_json::Value) -> bool {
        match want {
            serde_json::Value::Array(a) => a.iter().any(|w| one(v, w)),
            serde_json::Value::Number(n) => {
                v.as_f64() == n.as_f64()
                    || v.as_str().and_then(|s| s.trim().parse::<f64>().ok()) == n.as_f64()
            }
            serde_json::Value::String(w) => v.as_str().is_some_and(|s| s.trim() == w),
            _ => v == want,
        }
    }
    let Some(f) = filter else { return true };
    f.iter()
        .all(|(k, want)| props.and_then(|p| p.get(k)).is_some_and(|v| one(v, want)))
}

/// Reads a rings file or GeoJSON into raw walls.
pub fn parse_wall_json(
    j: &serde_json::Value,
    interior: Option<Interior>,
    filter: Option<&Filter>,
) -> std::result::Result<Vec<RawWall>, String> {
    let ring = |v: &serde_json::Value| -> std::result::Result<Vec<[f64; 2]>, String> {
        v.as_array()
            .ok_or("a ring must be a list of [x, y]")?
            .iter()
            .enumerate()
            .map(|(k, p)| match p.as_array().map(|a| a.as_slice()) {
                Some([x, y, ..]) => match (x.as_f64(), y.as_f64()) {
                    (Some(x), Some(y)) => Ok([x, y]),
                    _ => Err(format!("vertex {} is not a pair of numbers", k + 1)),
                },
                _ => Err(format!("vertex {} is not [x, y]", k + 1)),
            })
            .collect()
    };
    if let Some(rings) = j.get("rings") {
        let inside =
            interior.unwrap_or_else(|| match j.get("interior_is").and_then(|v| v.as_str()) {
                Some(s) if s.starts_with("land") => Interior::Land,
                _ => Interior::Water,
            });
        let roles: Vec<&str> = j
            .get("ring_roles")
            .and_then(|r| r.as_array())
            .map(|r| r.iter().map(|v| v.as_str().unwrap_or("outer")).collect())
            .unwrap_or_default();
        let flip = |i: Interior| {
            if i == Interior::Land {
                Interior::Water
            } else {
                Interior::Land
            }
        };
        return rings
            .as_array()
            .ok_or("`rings` must be a list")?
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let hole = roles.get(k) == Some(&"hole");
                Ok((ring(r)?, true, if hole { flip(inside) } else { inside }))
            })
            .collect();
    }
    let inside = interior.unwrap_or(Interior::Water);
    let gj =
        geojson::GeoJson::from_json_value(j.clone()).map_err(|e| format!("not GeoJSON: {e}"))?;
    let mut out = Vec::new();
    let (mut read, mut kept) = (0usize, 0usize);
    let mut feature = |f: &geojson::Feature, out: &mut Vec<RawWall>| {
        read += 1;
        if !matches(f.properties.as_ref(), filter) {
            return Ok(());
        }
        kept += 1;
        match &f.geometry {
            Some(g) => geometry_walls(&g.value, inside, out),
            None => Ok(()),
        }
    };
    match &gj {
        geojson::GeoJson::Geometry(g) => geometry_walls(&g.value, inside, &mut out)?,
        geojson::GeoJson::Feature(f) => feature(f, &mut out)?,
        geojson::GeoJson::FeatureCollection(fc) => {
            for f in &fc.features {
                feature(f, &mut out)?;
            }
        }
    }
    if filter.is_some() && kept == 0 {
        return Err(format!(
            "no feature of the {read} matches the filter {}",
            serde_json::to_string(&filter).unwrap_or_default()
        ));
    }
    Ok(out)
}

/// The walls of one GeoJSON geometry: a polygon's first ring encloses `inside`, its holes the
/// other; lines are chains.
fn geometry_walls(
    g: &geojson::Value,
    inside: Interior,
    out: &mut Vec<RawWall>,
) -> std::result::Result<(), String> {
    use geojson::Value as V;
    let xy = |r: &[Vec<f64>]| -> std::result::Result<Vec<[f64; 2]>, String> {
        r.iter()
            .enumerate()
            .map(|(k, p)| match p.as_slice() {
                [x, y, ..] => Ok([*x, *y]),
                _ => Err(format!("vertex {} is not [x, y]", k + 1)),
            })
            .collect()
    };
    let polygon = |p: &[Vec<Vec<f64>>], out: &mut Vec<RawWall>| {
        for (k, r) in p.iter().enumerate() {
            let mut pts = xy(r)?;
            // GeoJSON rings repeat the first vertex; `clean` drops it.
            pts.dedup();
            out.push((pts, true, if k == 0 { inside } else { inside.other() }));
        }
        Ok::<(), String>(())
    };
    match g {
        V::Polygon(p) => polygon(p, out)?,
        V::MultiPolygon(ps) => {
            for p in ps {
                polygon(p, out)?;
            }
        }
        V::LineString(l) => out.push((xy(l)?, false, Interior::Water)),
        V::MultiLineString(ls) => {
            for l in ls {
                out.push((xy(l)?, false, Interior::Water));
            }
        }
        V::GeometryCollection(gs) => {
            for g in gs {
                geometry_walls(&g.value, inside, out)?;
            }
        }
        other => {
            return Err(format!(
                "GeoJSON type `{}` is not a wall",
                other.type_name()
            ));
        }
    }
    Ok(())
}

/// The box of half-side `r` round `p`, for the BVH's box queries.
fn query_box(p: [f64; 2], r: f64) -> parry2d_f64::bounding_volume::Aabb {
    let q = Vector::new(p[0], p[1]);
    parry2d_f64::bounding_volume::Aabb::new(q - Vector::splat(r), q + Vector::splat(r))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A star-shaped ring: vertex k at radius `radii[k]`, angles evenly spaced.
    fn star(radii: &[f64]) -> Vec<[f64; 2]> {
        let n = radii.len() as f64;
        radii
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / n;
                [r * a.cos(), r * a.sin()]
            })
            .collect()
    }

    /// A 37-point star of radii 5 and 3.1 in turn: concave and convex corners all round.
    fn jagged_star() -> Vec<[f64; 2]> {
        star(
            &(0..37)
                .map(|k| if k % 2 == 0 { 5.0 } else { 3.1 })
                .collect::<Vec<_>>(),
        )
    }

    /// Whether each segment within `r` of `p` may hide water from it.
    fn hiding(walls: &Walls, p: [f64; 2], r: f64) -> Vec<([[f64; 2]; 2], bool)> {
        let mut out = Vec::new();
        walls.for_each_segment_near(p, r, |_, _, _, seg, may_hide| out.push((seg, may_hide)));
        out
    }

    /// Inside a round lake of 10⁴ segments no segment can hide water, from the middle or
    /// from next to the wall; in an L-shaped room the two walls that meet at the inner
    /// (reflex) corner can, seen from near it, and the far walls cannot; a thin wall always
    /// can; and before `set_sight` every segment may.
    #[test]
    fn segments_that_cannot_hide_water_are_found() {
        let ring: Vec<[f64; 2]> = (0..10_000)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / 1e4;
                [10.0 * a.cos(), 10.0 * a.sin()]
            })
            .collect();
        let mut lake = Walls::new(vec![clean(&ring, true, Interior::Water).unwrap()]);
        let p = [9.8, 0.0];
        assert!(hiding(&lake, p, 0.5).iter().all(|s| s.1));
        lake.set_sight(0.4);
        let near = hiding(&lake, p, 0.5);
        assert!(near.len() > 100, "{} segments within 0.5 m", near.len());
        assert!(near.iter().all(|s| !s.1));

        let room = [
            [0.0, 0.0],
            [4.0, 0.0],
            [4.0, 2.0],
            [2.0, 2.0],
            [2.0, 4.0],
            [0.0, 4.0],
        ];
        let mut room = Walls::new(vec![clean(&room, true, Interior::Water).unwrap()]);
        room.set_sight(1.0);
        // Near the inner corner (2, 2): its two walls hide (the other wing lies beyond each),
        // and the outer walls, 1.5 m away, do not.
        for (seg, may_hide) in hiding(&room, [1.5, 1.5], 2.0) {
            let inner = seg.contains(&[2.0, 2.0]);
            assert_eq!(may_hide, inner, "{seg:?}");
        }
        // Far from the corner nothing hides: the inner walls' land side is clear for more
        // than sight + distance.
        assert!(hiding(&room, [0.5, 0.5], 0.6).iter().all(|s| !s.1));

        let mut thin = Walls::new(vec![Wall {
            points: vec![[0.0, 0.0], [1.0, 0.0]],
            closed: false,
        }]);
        thin.set_sight(1.0);
        assert!(hiding(&thin, [0.5, 0.2], 0.5).iter().all(|s| s.1));
    }

    /// The near-wall mask never calls a point far that has a wall within r (checked against
    /// brute force over a jagged star and a thin chain), and calls far every point farther
    /// than 2√2 cells from all walls (no point of its 3 × 3 block of cells can hold a wall).
    #[test]
    fn the_near_wall_mask_is_conservative_and_useful() {
        let star = jagged_star();
        let walls = vec![
            clean(&star, true, Interior::Water).unwrap(),
            clean(&[[-1.0, 0.3], [1.7, -0.2]], false, Interior::Water).unwrap(),
        ];
        let mut w = Walls::new(walls.clone());
        let reach = 0.4;
        // A finer mask for the small radii as well: each query must stay conservative.
        w.set_reaches(&[0.1, reach]);
        let cell = reach / 0.75;
        for i in 0..300 {
            for j in 0..300 {
                let p = [
                    -6.0 + 12.0 * i as f64 / 299.0,
                    -6.0 + 12.0 * j as f64 / 299.0,
                ];
                let d = walls
                    .iter()
                    .flat_map(|w| {
                        let n = w.points.len();
                        let segs = if w.closed { n } else { n - 1 };
                        (0..segs).map(move |k| (w.points[k], w.points[(k + 1) % n]))
                    })
                    .map(|(a, b)| segment_distance(p, a, b))
                    .fold(f64::INFINITY, f64::min);
                for r in [0.05, 0.075, 0.2, reach] {
                    if w.far(p, r) {
                        assert!(d >= r, "{p:?}: called far for r = {r}, wall at {d}");
                    }
                }
                if d > 2.0 * 2f64.sqrt() * cell {
                    assert!(w.far(p, reach), "{p:?}: {d} from the walls, not called far");
                }
                // The fine mask is what keeps the band of "near" points narrow.
                if d > 2.0 * 2f64.sqrt() * 0.1 / 0.75 {
                    assert!(
                        w.far(p, 0.1),
                        "{p:?}: {d} from the walls, not far for r = 0.1"
                    );
                }
            }
        }
    }

    /// The masks' lists stand in for the BVH's box queries: every segment within r, none
    /// else, and in the order the BVH yields them (loops' leaves, then chains'), so that a
    /// caller keeping the first of equals or summing in order gets the same bits. Checked
    /// against the BVH itself over a star-shaped outline, an island and a thin wall, at radii
    /// each mask answers for and one beyond them all.
    #[test]
    fn mask_lists_give_the_bvh_queries_segments_in_its_order() {
        let star = jagged_star();
        let island: Vec<[f64; 2]> = (0..12)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / 12.0;
                [1.5 + 0.6 * a.cos(), -1.0 + 0.4 * a.sin()]
            })
            .collect();
        let walls = vec![
            clean(&star, true, Interior::Water).unwrap(),
            clean(&island, true, Interior::Land).unwrap(),
            clean(
                &[[-1.0, 0.3], [1.7, -0.2], [2.0, 1.5]],
                false,
                Interior::Water,
            )
            .unwrap(),
        ];
        let mut w = Walls::new(walls);
        w.set_reaches(&[0.1, 0.4, 1.0]);
        let by_bvh = |p: [f64; 2], r: f64| {
            let mut out = Vec::new();
            for (pl, closed) in [(&w.loops, true), (&w.chains, false)] {
                let Some(pl) = pl else { continue };
                for s in pl.bvh().intersect_aabb(&query_box(p, r)) {
                    let seg = pl.segment(s);
                    let (a, b) = ([seg.a.x, seg.a.y], [seg.b.x, seg.b.y]);
                    let d = segment_distance(p, a, b);
                    // (A point on a thin wall has no side: the query skips it.)
                    if d < r && (closed || d > 0.0) {
                        out.push([a, b]);
                    }
                }
            }
            out
        };
        let (mut compared, mut nonempty) = (0, 0);
        for i in 0..121 {
            for j in 0..121 {
                let p = [-6.0 + 0.1 * i as f64, -6.0 + 0.1 * j as f64];
                for r in [0.05, 0.1, 0.3, 0.75, 2.0] {
                    let mut got = Vec::new();
                    w.for_each_segment_near(p, r, |_, _, _, s, _| got.push(s));
                    let want = by_bvh(p, r);
                    assert_eq!(got, want, "at {p:?}, r = {r}");
                    let any = w.walls.iter().any(|wall| {
                        let n = wall.points.len();
                        let segs = if wall.closed { n } else { n - 1 };
                        (0..segs).any(|k| {
                            segment_distance(p, wall.points[k], wall.points[(k + 1) % n]) < r
                        })
                    });
                    assert_eq!(w.any_within(p, r), any, "at {p:?}, r = {r}");
                    compared += 1;
                    nonempty += usize::from(!want.is_empty());
                }
            }
        }
        // The comparison must have met walls, many at once somewhere.
        assert!(nonempty > compared / 10, "{nonempty} of {compared}");
    }

    #[test]
    fn queries_match_brute_force_segment_distances() {
        // A 64-gon of radius 1: parry's pruned nearest point against all segments.
        let n = 64;
        let ring: Vec<[f64; 2]> = (0..n)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                [a.cos(), a.sin()]
            })
            .collect();
        let walls = Walls::new(vec![clean(&ring, true, Interior::Water).unwrap()]);
        let seg_dist = |p: [f64; 2], a: [f64; 2], b: [f64; 2]| {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let t =
                (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
        };
        for k in 0..500 {
            let r = 0.05 + 1.4 * (k as f64 / 500.0);
            let a = k as f64 * 2.399;
            let p = [r * a.cos(), r * a.sin()];
            let brute = (0..n)
                .map(|s| seg_dist(p, ring[s], ring[(s + 1) % n]))
                .fold(f64::MAX, f64::min);
            match walls.nearest(p, 0.3) {
                Some(h) => {
                    assert!((h.d - brute).abs() < 1e-12, "{p:?}: {} vs {brute}", h.d);
                    let inside = crate::geometry::point_in_ring(&ring, p);
                    assert_eq!(h.outside, !inside && brute > 1e-9, "{p:?}");
                    // The normal points into the disc.
                    assert!(h.n[0] * -p[0] + h.n[1] * -p[1] > 0.0);
                }
                None => assert!(brute >= 0.3 - 1e-12, "{p:?}: missed a wall at {brute}"),
            }
        }
    }

    proptest::proptest! {
        /// Random star-shaped loops (concave, 12–60 vertices, radii 0.3–1) and random points:
        /// the pruned nearest query (through the near-wall mask) finds the brute-force
        /// distance to 1e-12 whenever a wall is within the query radius, and nothing
        /// otherwise; the segment listing holds exactly the segments within it; and
        /// `any_within` says whether there is one.
        #[test]
        fn wall_queries_match_brute_force_on_random_loops(
            radii in proptest::collection::vec(0.3f64..1.0, 12..60),
            px in -1.5f64..1.5,
            py in -1.5f64..1.5,
            reach in 0.02f64..0.5,
        ) {
            let (n, ring) = (radii.len(), star(&radii));
            let mut walls = Walls::new(vec![clean(&ring, true, Interior::Water).unwrap()]);
            walls.set_reach(reach);
            let p = [px, py];
            let seg_dist = |a: [f64; 2], b: [f64; 2]| {
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy))
                    .clamp(0.0, 1.0);
                (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
            };
            let dists: Vec<f64> = (0..n).map(|s| seg_dist(ring[s], ring[(s + 1) % n])).collect();
            let brute = dists.iter().cloned().fold(f64::MAX, f64::min);
            match walls.nearest(p, reach) {
                Some(h) => proptest::prop_assert!((h.d - brute).abs() < 1e-12, "{} vs {}", h.d, brute),
                None => proptest::prop_assert!(brute >= reach - 1e-12, "missed a wall at {}", brute),
            }
            let mut listed = 0;
            walls.for_each_segment_near(p, reach, |d, _, _, _, _| {
                assert!(d < reach + 1e-12);
                listed += 1;
            });
            let within = dists.iter().filter(|&&d| d < reach).count();
            proptest::prop_assert_eq!(listed, within);
            // The existence query: a segment within reach or none, as brute force says (a
            // distance within 1e-12 of the reach may go either way).
            if (brute - reach).abs() > 1e-12 {
                proptest::prop_assert_eq!(walls.any_within(p, reach), brute < reach);
            }
        }

        /// Random star-shaped lakes with a random island: from a point in the water, no
        /// segment said unable to hide water has any water point within the sight on the far
        /// side of its line (so the visibility's blocking by it is exactly 0).
        #[test]
        fn segments_that_cannot_hide_water_hide_none(
            radii in proptest::collection::vec(0.3f64..1.0, 12..60),
            island in (-0.1f64..0.1, -0.1f64..0.1, 0.02f64..0.15),
            px in -1.0f64..1.0,
            py in -1.0f64..1.0,
            sight in 0.02f64..0.4,
        ) {
            let ring = star(&radii);
            let (cx, cy, r) = island;
            let isle: Vec<[f64; 2]> = (0..7)
                .map(|k| {
                    let a = 2.0 * std::f64::consts::PI * k as f64 / 7.0;
                    let rr = if k % 2 == 0 { r } else { 0.5 * r };
                    [cx + rr * a.cos(), cy + rr * a.sin()]
                })
                .collect();
            let mut walls = Walls::new(vec![
                clean(&ring, true, Interior::Water).unwrap(),
                clean(&isle, true, Interior::Land).unwrap(),
            ]);
            walls.set_sight(sight);
            let a = [px, py];
            proptest::prop_assume!(walls.contains(a));
            let segs = hiding(&walls, a, 1.6 * sight);
            for k in 0..400 {
                // A spiral of points over the disc of radius `sight` round a.
                let (t, rho) = (2.4 * k as f64, sight * ((k as f64 + 0.5) / 400.0).sqrt());
                let b = [a[0] + rho * t.cos(), a[1] + rho * t.sin()];
                if !walls.contains(b) {
                    continue;
                }
                for &([c, d], may_hide) in &segs {
                    if may_hide {
                        continue;
                    }
                    let side = |p: [f64; 2]| (p[0] - c[0]) * (d[1] - c[1]) - (p[1] - c[1]) * (d[0] - c[0]);
                    proptest::prop_assert!(
                        side(a) * side(b) >= 0.0,
                        "segment {:?} cannot hide, yet {:?} and {:?} lie either side", [c, d], a, b
                    );
                }
            }
        }
    }

    #[test]
    fn rings_and_geojson_files_parse() {
        let rings: serde_json::Value = serde_json::json!({
            "rings": [[[0, 0], [1, 0], [0, 1]]], "ring_roles": ["outer"], "interior_is": "land (islands)"
        });
        let r = parse_wall_json(&rings, None, None).unwrap();
        assert_eq!(r[0].2, Interior::Land);
        let poly = serde_json::json!({"type": "Polygon", "coordinates": [[[0,0],[4,0],[4,4],[0,4],[0,0]], [[1,1],[1,2],[2,2],[1,1]]]});
        let r = parse_wall_json(&poly, None, None).unwrap();
        assert_eq!(
            (r.len(), r[0].2, r[1].2),
            (2, Interior::Water, Interior::Land)
        );
        assert_eq!(r[0].0.len(), 5, "closing vertex dropped later by clean");
        let line = serde_json::json!({"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[0,0],[1,1]]}});
        assert!(!parse_wall_json(&line, None, None).unwrap()[0].1);
        assert!(
            parse_wall_json(
                &serde_json::json!({"type": "Point", "coordinates": [0, 0]}),
                None,
                None
            )
            .is_err()
        );
    }
}
