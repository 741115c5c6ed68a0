//! The rest state a scene's water returns to: the level η₀ of a body filled still, or a
//! scene-wide rest level such as sea level (prebalanced.md §2, pitfall 2).
//!
//! The balanced pressure form measures pressure against the rest depth
//! H(x) = (η₀ − b(x))₊, a field in space: where the water stands at η₀ every force vanishes
//! exactly, whatever the particle arrangement, the walls or the bed. Where a scene has no rest
//! state (a dam break onto dry land) H = 0 and the form is the plain variational one.
//!
//! A body filled to a `level` (or of uniform `depth` over a flat bed) is at rest only when
//! nothing holds it in but walls and terrain: its region's outline must be dry, walled, or
//! shared with another body at the same level. A reservoir whose outline crosses its own water
//! (the Olinda dam break: a rectangle filled to 35 m on a slope) is released at t = 0, and
//! measuring it against its starting level would be wrong everywhere it drains, so it gets no
//! rest level ([`RestBody::at_rest`] is false, with the reason).

use crate::world::fluid;
use crate::world::fluid::FluidSpec;
use crate::world::terrain::Terrain;
use crate::world::walls::Walls;
use serde::Serialize;

/// The region of one body at rest, and its level.
#[derive(Debug, Clone)]
struct Region {
    level: f64,
    min: [f64; 2],
    max: [f64; 2],
    /// None for a rectangle.
    polygon: Option<Vec<[f64; 2]>>,
}

impl Region {
    #[inline]
    fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.min[0]
            && x <= self.max[0]
            && y >= self.min[1]
            && y <= self.max[1]
            && self
                .polygon
                .as_ref()
                .is_none_or(|p| crate::geometry::point_in_ring(p, [x, y]))
    }
}

/// The rest level as a field in space: the level of the first body at rest whose region holds
/// the point, else the scene's rest level, else none.
#[derive(Debug, Clone, Default)]
pub struct RestLevel {
    regions: Vec<Region>,
    scene: Option<f64>,
    /// In 1D only x counts (particles lie on y = 0 whatever a region's y extent).
    one_d: bool,
}

impl RestLevel {
    /// No rest state anywhere: the balanced form is the plain variational form.
    pub fn none() -> RestLevel {
        RestLevel::default()
    }

    /// One level η₀ everywhere (m).
    pub fn uniform(level: f64) -> RestLevel {
        RestLevel {
            scene: Some(level),
            ..RestLevel::default()
        }
    }

    /// True when no point has a rest level.
    pub fn is_none(&self) -> bool {
        self.regions.is_empty() && self.scene.is_none()
    }

    /// The rest level at (x, y) (m), if any.
    #[inline]
    pub fn level_at(&self, x: f64, y: f64) -> Option<f64> {
        let y = if self.one_d { 0.0 } else { y };
        self.regions
            .iter()
            .find(|r| r.contains(x, y))
            .map(|r| r.level)
            .or(self.scene)
    }

    /// The rest depth H = (η₀ − b)₊ at (x, y) over a bed at elevation `b` (m); 0 where the
    /// point has no rest level. Where H > 0, ∇H = −∇b; elsewhere ∇H = 0.
    #[inline]
    pub fn depth(&self, x: f64, y: f64, b: f64) -> f64 {
        match self.level_at(x, y) {
            Some(level) => (level - b).max(0.0),
            None => 0.0,
        }
    }

    /// The rest level (m) of every point, for `summary.json`: the scene's and each body's.
    pub fn describe(&self) -> (Option<f64>, Vec<f64>) {
        (self.scene, self.regions.iter().map(|r| r.level).collect())
    }
}

/// Whether one `[[fluid]]` body is at rest, as `shallows check` and `summary.json` report it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RestBody {
    /// The body's number in the scene (1-based).
    pub body: usize,
    /// Its surface level (m), if it has one: `level`, or bed + `depth` over a flat bed.
    pub level: Option<f64>,
    /// True when the body starts at rest: nothing but walls, dry terrain or a body at the same
    /// level holds it in.
    pub at_rest: bool,
    /// Why it is or is not at rest.
    pub reason: String,
}

/// How far apart (m) the outline of a body is sampled when deciding whether it is closed,
/// relative to the particle spacing.
const OUTLINE_SAMPLES_PER_DX: f64 = 2.0;

/// Decides which bodies of a scene are at rest and builds the rest-level field from them and
/// from the scene-wide `rest_level`. `force[k]` is the body's `rest` key: `Some(true)` or
/// `Some(false)` overrides the decision. `period` is the scene's periodic intervals: an
/// outline on a periodic boundary is no edge.
#[allow(clippy::too_many_arguments)]
pub fn build(
    bodies: &[FluidSpec],
    scene_level: Option<f64>,
    terrain: &Terrain,
    walls: Option<&Walls>,
    dx: f64,
    dims: u8,
    period: [Option<[f64; 2]>; 2],
) -> (RestLevel, Vec<RestBody>) {
    let mut rest = RestLevel {
        scene: scene_level,
        one_d: dims == 1,
        ..RestLevel::default()
    };
    let mut report = Vec::new();
    let levels: Vec<Option<f64>> = bodies.iter().map(|b| surface_level(b, terrain)).collect();
    for (k, body) in bodies.iter().enumerate() {
        let Some((min, max)) = fluid::bounds(body) else {
            continue;
        };
        let level = levels[k];
        let stacked = bodies
            .iter()
            .enumerate()
            .position(|(j, b)| j != k && overlap(body, b, dx));
        let (at_rest, reason) = match (body.rest, level) {
            (Some(false), _) => (false, "`rest = false` in the scene".to_string()),
            (None, Some(_)) if stacked.is_some() => (
                false,
                format!(
                    "its region overlaps body {}'s, so their water stacks above its level",
                    stacked.map_or(0, |j| j + 1)
                ),
            ),
            (_, None) => (
                false,
                "its surface is not level (a uniform depth over a sloping bed)".to_string(),
            ),
            (Some(true), Some(_)) => (true, "`rest = true` in the scene".to_string()),
            (None, Some(level)) => match open_edge(
                body, k, level, &levels, bodies, terrain, walls, dx, dims, period,
            ) {
                None => (
                    true,
                    "its outline is dry, walled or shared with water at the same level".into(),
                ),
                Some(q) => (
                    false,
                    format!(
                        "its water reaches the edge of its region unwalled at ({:.6}, {:.6}), so it is released at t = 0",
                        q[0], q[1]
                    ),
                ),
            },
        };
        if at_rest && let Some(level) = level {
            rest.regions.push(Region {
                level,
                min,
                max,
                polygon: body.polygon.clone(),
            });
        }
        report.push(RestBody {
            body: k + 1,
            level,
            at_rest,
            reason,
        });
    }
    (rest, report)
}

/// The surface level of a body: its `level`, or the flat bed's elevation plus its `depth`.
fn surface_level(body: &FluidSpec, terrain: &Terrain) -> Option<f64> {
    match (body.level, body.depth) {
        (Some(level), _) => Some(level),
        (None, Some(d)) if terrain.is_flat() => Some(terrain.elevation(0.0, 0.0) + d),
        _ => None,
    }
}

/// A point on the outline of body `k` where its water meets the region's edge in the open
/// (not dry, not walled, not inside another body at the same level), if there is one.
#[allow(clippy::too_many_arguments)]
fn open_edge(
    body: &FluidSpec,
    k: usize,
    level: f64,
    levels: &[Option<f64>],
    bodies: &[FluidSpec],
    terrain: &Terrain,
    walls: Option<&Walls>,
    dx: f64,
    dims: u8,
    period: [Option<[f64; 2]>; 2],
) -> Option<[f64; 2]> {
    let (min, max) = fluid::bounds(body)?;
    let outline: Vec<[f64; 2]> = match &body.polygon {
        Some(p) if body.rectangle.is_none() => p.clone(),
        _ => vec![min, [max[0], min[1]], max, [min[0], max[1]]],
    };
    let on_period = |a: [f64; 2], b: [f64; 2]| {
        (0..2).any(|axis| {
            period[axis].is_some_and(|[lo, hi]| {
                let edge = |c: f64| {
                    (c - lo).abs() < 1e-9 * (1.0 + lo.abs())
                        || (c - hi).abs() < 1e-9 * (1.0 + hi.abs())
                };
                a[axis] == b[axis] && edge(a[axis])
            })
        })
    };
    let wet = |q: [f64; 2]| {
        let q = if dims == 1 { [q[0], 0.0] } else { q };
        if terrain.elevation(q[0], q[1]) >= level {
            return false;
        }
        if let Some(w) = walls
            && (!w.contains(q) || w.nearest(q, 0.5 * dx).is_some())
        {
            return false;
        }
        // Water at the same level on the other side continues this body.
        !bodies.iter().enumerate().any(|(j, b)| {
            j != k
                && levels[j].is_some_and(|lj| (lj - level).abs() <= 1e-9 * (1.0 + level.abs()))
                && body_contains(b, q, dx)
        })
    };
    for e in 0..outline.len() {
        let (a, b) = (outline[e], outline[(e + 1) % outline.len()]);
        if on_period(a, b) {
            continue;
        }
        // In 1D a body is a segment of the x axis: only its two ends are edges.
        if dims == 1 && a[0] == b[0] {
            // A vertical edge: its one point on y = 0.
            if wet([a[0], 0.0]) {
                return Some([a[0], 0.0]);
            }
            continue;
        }
        if dims == 1 {
            continue;
        }
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = ((len / dx) * OUTLINE_SAMPLES_PER_DX).ceil().max(1.0) as usize;
        for s in 0..=n {
            let t = s as f64 / n as f64;
            let q = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            if wet(q) {
                return Some(q);
            }
        }
    }
    None
}

/// True when the regions of `a` and `b` overlap by more than a spacing (their boxes, and for
/// polygons a point inside both): their water stacks. Bodies that only share an edge do not.
fn overlap(a: &FluidSpec, b: &FluidSpec, dx: f64) -> bool {
    let (Some((a0, a1)), Some((b0, b1))) = (fluid::bounds(a), fluid::bounds(b)) else {
        return false;
    };
    let lo = [a0[0].max(b0[0]), a0[1].max(b0[1])];
    let hi = [a1[0].min(b1[0]), a1[1].min(b1[1])];
    if hi[0] - lo[0] <= dx || hi[1] - lo[1] <= dx.min(0.5 * (a1[1] - a0[1])) {
        return false;
    }
    if a.polygon.is_none() && b.polygon.is_none() {
        return true;
    }
    // Sample the boxes' intersection on a grid of spacings.
    let n = 16;
    (0..n * n).any(|k| {
        let q = [
            lo[0] + (hi[0] - lo[0]) * ((k % n) as f64 + 0.5) / n as f64,
            lo[1] + (hi[1] - lo[1]) * ((k / n) as f64 + 0.5) / n as f64,
        ];
        let inside = |f: &FluidSpec| {
            f.polygon
                .as_ref()
                .is_none_or(|p| crate::geometry::point_in_ring(p, q))
        };
        inside(a) && inside(b)
    })
}

/// True when `q` lies in body `b`'s region, grown by half a spacing so that two bodies that
/// share an edge contain each other's outline.
fn body_contains(b: &FluidSpec, q: [f64; 2], dx: f64) -> bool {
    let Some((min, max)) = fluid::bounds(b) else {
        return false;
    };
    let m = 0.5 * dx;
    if q[0] < min[0] - m || q[0] > max[0] + m || q[1] < min[1] - m || q[1] > max[1] + m {
        return false;
    }
    match &b.polygon {
        Some(p) if b.rectangle.is_none() => {
            crate::geometry::point_in_ring(p, q)
                || [[m, 0.0], [-m, 0.0], [0.0, m], [0.0, -m]]
                    .iter()
                    .any(|o| crate::geometry::point_in_ring(p, [q[0] + o[0], q[1] + o[1]]))
        }
        _ => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Rect;

    fn body(min: [f64; 2], max: [f64; 2], level: Option<f64>, depth: Option<f64>) -> FluidSpec {
        FluidSpec {
            rectangle: Some(Rect { min, max }),
            polygon: None,
            depth,
            level,
            velocity: [0.0; 2],
            rest: None,
            hump: None,
        }
    }

    #[test]
    fn a_bowl_filled_below_its_rim_is_at_rest_and_a_released_reservoir_is_not() {
        let bowl = Terrain::Paraboloid {
            z0: 1.0,
            radius: 10.0,
            centre: [0.0, 0.0],
        };
        // b = r²/100: the level 0.5 reaches r = 7.07, inside the 16 m box.
        let still = body([-8.0, -8.0], [8.0, 8.0], Some(0.5), None);
        // A box reaching only 5 m out cuts the water at its edge.
        let cut = body([-5.0, -5.0], [5.0, 5.0], Some(0.5), None);
        let (rest, report) = build(&[still], None, &bowl, None, 0.2, 2, [None, None]);
        assert!(report[0].at_rest, "{:?}", report[0]);
        let (_, cut) = build(&[cut], None, &bowl, None, 0.2, 2, [None, None]);
        assert!(!cut[0].at_rest, "{:?}", cut[0]);
        assert_eq!(rest.level_at(0.0, 0.0), Some(0.5));
        assert_eq!(rest.level_at(9.0, 0.0), None);
        assert!((rest.depth(1.0, 0.0, 0.01) - 0.49).abs() < 1e-15);
        assert_eq!(rest.depth(9.0, 0.0, 0.81), 0.0);
    }

    #[test]
    fn bodies_sharing_an_edge_at_one_level_are_one_lake() {
        let flat = Terrain::Flat(0.0);
        let a = body([0.0, 0.0], [1.0, 1.0], Some(0.3), None);
        let b = body([1.0, 0.0], [2.0, 1.0], Some(0.3), None);
        let outline = crate::world::outline::Wall {
            points: vec![[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]],
            closed: true,
        };
        let walls = Walls::new(vec![outline]);
        let (_, report) = build(
            &[a.clone(), b.clone()],
            None,
            &flat,
            Some(&walls),
            0.05,
            2,
            [None, None],
        );
        assert!(report.iter().all(|r| r.at_rest), "{report:?}");
        // The same two at different levels are a dam break.
        let b_lower = body([1.0, 0.0], [2.0, 1.0], Some(0.1), None);
        let (rest, report) = build(
            &[a, b_lower],
            None,
            &flat,
            Some(&walls),
            0.05,
            2,
            [None, None],
        );
        assert!(report.iter().all(|r| !r.at_rest), "{report:?}");
        assert!(rest.is_none());
    }

    #[test]
    fn bodies_stacked_on_one_region_are_not_at_rest() {
        let flat = Terrain::Flat(0.0);
        let a = body([0.0, 0.0], [1.0, 0.5], None, Some(0.5));
        let (_, report) = build(
            &[a.clone(), a],
            None,
            &flat,
            None,
            0.025,
            2,
            [None, Some([0.0, 0.5])],
        );
        assert!(report.iter().all(|r| !r.at_rest), "{report:?}");
    }

    #[test]
    fn a_periodic_channel_has_no_edge_across_its_period() {
        let flat = Terrain::Flat(0.0);
        let lake = body([0.0, 0.0], [20.0, 1.0], Some(0.5), None);
        let (_, report) = build(
            std::slice::from_ref(&lake),
            None,
            &flat,
            None,
            0.1,
            1,
            [Some([0.0, 20.0]), None],
        );
        assert!(report[0].at_rest, "{:?}", report[0]);
        let (_, report) = build(&[lake], None, &flat, None, 0.1, 1, [None, None]);
        assert!(!report[0].at_rest, "{:?}", report[0]);
    }
}
