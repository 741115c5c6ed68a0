//! The water region a scene's walls bound, rebuilt when its loops touch, overlap or cross.
//!
//! Walls are the boundary of a region: water = (the water loops) minus (the land loops), taken
//! in order of nesting, so that an island in a lake on an island comes out right. GIS data
//! seldom satisfies "no two rings cross": neighbouring buildings and boroughs share edges, a
//! coastline of thousands of vertices touches itself once, a DEM's NODATA hole overlaps the
//! lake's own shoreline, a contour of steep terrain pinches. Such loops are combined here by
//! the boolean operations of the `geo` crate (i_overlay underneath), with the non-zero fill
//! rule on rings oriented positively, so that shared edges dissolve, overlaps merge, a bow-tie
//! keeps both its lobes and a zero-width spike disappears. Open chains (thin walls, inlets)
//! are kept where they lie in the water, clipped where they run onto land.
//!
//! What was repaired is returned as a [`Repair`], which `shallows check`, the run's stderr and
//! `summary.json` report; loops that already bound a valid region never come here, so a valid
//! scene's walls are used exactly as written.

use super::outline::{Interior, Wall, clean};
use crate::geometry::xy;
use crate::geometry::{bounds, point_in_ring_strictly, signed_area};
use geo::{BooleanOps, Coord, LineString, MultiLineString, MultiPolygon, Polygon};
use serde::{Deserialize, Serialize};

/// What a repair changed, for the user to check.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Repair {
    /// Loops read.
    pub loops_in: usize,
    /// Loops of the repaired region.
    pub loops_out: usize,
    /// Loops that touched, overlapped or crossed another and were merged with it.
    pub merged: usize,
    /// Loops that touched or crossed themselves and were made valid.
    pub mended: usize,
    /// Open chains cut where they ran onto land.
    pub chains_clipped: usize,
    /// What changed and where, one line a group (the first 20).
    pub notes: Vec<String>,
}

impl std::fmt::Display for Repair {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "walls repaired: {} loops read, {} merged with a neighbour, {} mended where they crossed themselves, {} chains clipped; {} loops bound the water",
            self.loops_in, self.merged, self.mended, self.chains_clipped, self.loops_out
        )?;
        for n in &self.notes {
            write!(f, "\n  - {n}")?;
        }
        Ok(())
    }
}

/// A crossing the caller found: the two walls (indices into the walls given to [`repair`])
/// and where.
#[derive(Debug, Clone, Copy)]
pub struct Contact {
    /// The two walls, equal when a wall meets itself.
    pub walls: (usize, usize),
    /// A point where they meet (m).
    pub at: [f64; 2],
}

/// Most notes kept in a [`Repair`].
const NOTES: usize = 20;

/// The walls bounding the water region of `walls` (cleaned loops and chains), given the
/// contacts between them. `interior[k]` says what loop k encloses as written, and `label[k]`
/// names wall k for the report. Errors name what cannot be repaired.
pub fn repair(
    walls: &[Wall],
    interior: &[Interior],
    label: &[String],
    contacts: &[Contact],
) -> Result<(Vec<Wall>, Repair), String> {
    let loops: Vec<usize> = (0..walls.len()).filter(|&k| walls[k].closed).collect();
    let mut report = Repair {
        loops_in: loops.len(),
        ..Repair::default()
    };
    // Groups of loops in contact (union–find), and the loops that meet themselves.
    let mut parent: Vec<usize> = (0..walls.len()).collect();
    fn root(p: &mut [usize], mut k: usize) -> usize {
        while p[k] != k {
            p[k] = p[p[k]];
            k = p[k];
        }
        k
    }
    let mut mended = vec![None; walls.len()];
    let mut first_contact = vec![None; walls.len()];
    let mut clipped = vec![false; walls.len()];
    for c in contacts {
        let (a, b) = c.walls;
        if a == b {
            if walls[a].closed {
                mended[a].get_or_insert(c.at);
            }
            continue;
        }
        match (walls[a].closed, walls[b].closed) {
            (true, true) => {
                let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
                first_contact[a].get_or_insert(c.at);
                first_contact[b].get_or_insert(c.at);
            }
            (false, true) => clipped[a] = true,
            (true, false) => clipped[b] = true,
            (false, false) => {
                return Err(format!(
                    "{} crosses {} at {}: two thin walls cannot be merged into a region",
                    label[a],
                    label[b],
                    xy(c.at)
                ));
            }
        }
    }
    for &k in &loops {
        if let Some(at) = mended[k] {
            report.mended += 1;
            if report.notes.len() < NOTES {
                report.notes.push(format!(
                    "{} touches or crosses itself at {}: made valid",
                    label[k],
                    xy(at)
                ));
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for &k in &loops {
        if first_contact[k].is_some() {
            let r = root(&mut parent, k);
            groups.entry(r).or_default().push(k);
        }
    }
    for g in groups.values() {
        report.merged += g.len();
        if report.notes.len() < NOTES {
            let names: Vec<&str> = g.iter().take(3).map(|&k| label[k].as_str()).collect();
            let more = if g.len() > 3 {
                format!(" and {} more", g.len() - 3)
            } else {
                String::new()
            };
            report.notes.push(format!(
                "{}{more} touch, overlap or cross (first at {}): merged",
                names.join(", "),
                xy(first_contact[g[0]].unwrap())
            ));
        }
    }

    // Nesting: a loop's depth is the number of other loops around it.
    let rings: Vec<&[[f64; 2]]> = loops.iter().map(|&k| walls[k].points.as_slice()).collect();
    let boxes: Vec<[f64; 4]> = rings.iter().map(|r| bounds(r.iter().copied())).collect();
    let depth: Vec<usize> = (0..rings.len())
        .map(|i| {
            (0..rings.len())
                .filter(|&j| j != i && inside((rings[i], &boxes[i]), (rings[j], &boxes[j])))
                .count()
        })
        .collect();
    let max_depth = depth.iter().copied().max().unwrap_or(0);
    let water_at_top =
        (0..rings.len()).any(|i| depth[i] == 0 && interior[loops[i]] == Interior::Water);
    // With no outline the water is everywhere but on land: start from a box around it all,
    // whose own boundary is dropped at the end.
    let all = bounds(rings.iter().flat_map(|r| r.iter().copied()));
    let pad = 0.1 * (all[2] - all[0]).max(all[3] - all[1]) + 1.0;
    let frame = [all[0] - pad, all[1] - pad, all[2] + pad, all[3] + pad];
    let mut region = if water_at_top {
        MultiPolygon::new(Vec::new())
    } else {
        MultiPolygon::new(vec![polygon(&[
            [frame[0], frame[1]],
            [frame[2], frame[1]],
            [frame[2], frame[3]],
            [frame[0], frame[3]],
        ])])
    };
    let empty = MultiPolygon::<f64>::new(Vec::new());
    for d in 0..=max_depth {
        for kind in [Interior::Water, Interior::Land] {
            let polys: Vec<Polygon<f64>> = (0..rings.len())
                .filter(|&i| depth[i] == d && interior[loops[i]] == kind)
                .map(|i| polygon(rings[i]))
                .collect();
            if polys.is_empty() {
                continue;
            }
            // Each ring positively oriented, so the non-zero rule fills every part of every
            // ring once, overlaps included, and a self-crossing ring keeps all its lobes.
            let layer = MultiPolygon::new(polys)
                .union_with_fill_rule(&empty, geo::bool_ops::FillRule::NonZero);
            region = match kind {
                Interior::Water => region.union(&layer),
                Interior::Land => region.difference(&layer),
            };
        }
    }

    let mut out = Vec::new();
    for p in region.iter() {
        for (ring, kind) in std::iter::once((p.exterior(), Interior::Water))
            .chain(p.interiors().iter().map(|r| (r, Interior::Land)))
        {
            let mut pts: Vec<[f64; 2]> = ring.coords().map(|c| [c.x, c.y]).collect();
            if pts.len() > 1 && pts[0] == pts[pts.len() - 1] {
                pts.pop();
            }
            if !water_at_top && kind == Interior::Water && is_frame(&pts, &frame) {
                continue;
            }
            // A ring through one point twice (the waist of a bow-tie, two buildings meeting
            // at a corner) is two loops meeting there; rings of zero area are dropped.
            for piece in split_at_pinches(pts) {
                if let Ok(w) = clean(&piece, true, kind) {
                    out.push(w);
                }
            }
        }
    }
    report.loops_out = out.len();

    for (k, w) in walls.iter().enumerate().filter(|(_, w)| !w.closed) {
        if !clipped[k] {
            out.push(w.clone());
            continue;
        }
        report.chains_clipped += 1;
        let line = MultiLineString::new(vec![LineString::from(
            w.points
                .iter()
                .map(|p| Coord { x: p[0], y: p[1] })
                .collect::<Vec<_>>(),
        )]);
        let kept = region.clip(&line, false);
        let mut pieces = 0;
        for ls in kept.iter() {
            let pts: Vec<[f64; 2]> = ls.coords().map(|c| [c.x, c.y]).collect();
            if let Ok(piece) = clean(&pts, false, Interior::Water) {
                out.push(piece);
                pieces += 1;
            }
        }
        if report.notes.len() < NOTES {
            report.notes.push(format!(
                "{} runs onto land: {pieces} piece(s) in the water kept",
                label[k]
            ));
        }
    }
    Ok((out, report))
}

/// The water area the loops of `walls` enclose (m²): outlines count positive, land negative.
/// With no outline it is minus the land's area.
pub fn water_area(walls: &[Wall]) -> f64 {
    walls
        .iter()
        .filter(|w| w.closed)
        .map(|w| signed_area(&w.points))
        .sum()
}

/// Splits a closed ring wherever it passes through the same vertex twice.
fn split_at_pinches(ring: Vec<[f64; 2]>) -> Vec<Vec<[f64; 2]>> {
    let key = |p: [f64; 2]| (p[0].to_bits(), p[1].to_bits());
    let mut seen = std::collections::HashMap::with_capacity(ring.len());
    for (j, &p) in ring.iter().enumerate() {
        if let Some(&i) = seen.get(&key(p)) {
            let i: usize = i;
            let inner: Vec<[f64; 2]> = ring[i..j].to_vec();
            let outer: Vec<[f64; 2]> = ring[j..].iter().chain(&ring[..i]).copied().collect();
            let mut v = split_at_pinches(inner);
            v.extend(split_at_pinches(outer));
            return v;
        }
        seen.insert(key(p), j);
    }
    vec![ring]
}

/// Whether a contact left after the repair is a thin wall ending on another wall (a groyne on
/// its bank, a chain clipped at the shore): a joint the solver handles, not a crossing.
pub fn is_end_joint(walls: &[Wall], (a, b): (usize, usize), at: [f64; 2]) -> bool {
    let scale = at[0].abs().max(at[1].abs()).max(1.0);
    let end = |k: usize| {
        let w = &walls[k];
        !w.closed
            && [w.points[0], w.points[w.points.len() - 1]]
                .iter()
                .any(|p| (p[0] - at[0]).hypot(p[1] - at[1]) <= 1e-9 * scale)
    };
    a != b && (end(a) || end(b))
}

fn polygon(ring: &[[f64; 2]]) -> Polygon<f64> {
    let mut pts: Vec<Coord<f64>> = ring.iter().map(|p| Coord { x: p[0], y: p[1] }).collect();
    if signed_area(ring) < 0.0 {
        pts.reverse();
    }
    Polygon::new(LineString::from(pts), Vec::new())
}

/// Whether ring `a` lies inside ring `b`: judged by the first vertex of `a` strictly inside
/// or outside `b` (vertices on b's boundary, where touching rings meet, say nothing).
fn inside((a, ba): (&[[f64; 2]], &[f64; 4]), (b, bb): (&[[f64; 2]], &[f64; 4])) -> bool {
    if ba[0] < bb[0] || ba[1] < bb[1] || ba[2] > bb[2] || ba[3] > bb[3] {
        return false;
    }
    let scale = (bb[2] - bb[0]).max(bb[3] - bb[1]).max(1.0);
    for &p in a {
        match point_in_ring_strictly(b, p, 1e-9 * scale) {
            Some(v) => return v,
            None => continue,
        }
    }
    false
}

fn is_frame(pts: &[[f64; 2]], frame: &[f64; 4]) -> bool {
    let b = bounds(pts.iter().copied());
    let tol = 1e-9 * (frame[2] - frame[0]).max(frame[3] - frame[1]);
    (0..4).all(|k| (b[k] - frame[k]).abs() <= tol)
}
