//! Particles generated finer towards a body's dry edges (issue 18), for dam breaks onto dry
//! land.
//!
//! Ritter's depth a distance s behind a dry front is h = s² / (9 g t²), so the water beyond
//! the 1 %-depth point is s³ / (27 g t²) whatever the resolution (1.25·10⁻³ m² for a 1 m
//! dam at t = 0.4 s): a fortieth of one lattice particle at Δx = 0.05 m. The tip particle
//! then carries the water of the last 0.6 m of the fan, and where the SPH sum puts the front
//! is set by its kernel, not by the water. The water that ends up in the thin fan starts at
//! the dam, so a body generated finer there resolves the fan with no split (and no split's
//! transient) later.
//!
//! Towards every dry edge of a body (its outline where dry land lies beyond: not another
//! body, not a wall, not a periodic seam) the lattice cells are halved, level by level, while
//! their spacing exceeds the target Δx · clamp(d / (band Δx), finest, 1) at their centre, d
//! the distance to the nearest dry edge. Halving keeps each level a lattice of its own (in 2D
//! the children of a cell are four on a hexagonal pattern of half the spacing) and the
//! volume exact: each child carries a quarter (a half in 1D) of its parent's cell.
//! Each particle's reference depth, which sets its support (l = l₀ (d/h)^{1/D}), follows the
//! continuous target, d = depth · clamp(…)^D, not its level: with supports that jump by 2×
//! where the levels do, the jumps left the fan's error where the uniform lattice has it
//! (Ritter 1D at Δx = 0.05 m: 0.89 % against 0.90 %); with supports graded smoothly it fell
//! to 0.54 %.
//!
//! Where the levels meet, the sums are a few per cent off the depth (2.1 % high at a seam of
//! the shipped dam break), so generation (`setup`) settles the particles a support (2.6 Δx)
//! or more from a dry edge to their depth (F1, as for a body at rest) and leaves those nearer
//! their taper. The body then holds the sums' error more water than its outline (+0.15 % on
//! Ritter's 2D strip at Δx = 0.05 m), conserved exactly from then on. What it buys and costs:
//! README "Refinement and contacts".

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

/// `[model] dry_edges = { band = 10.0 }`: generate the bodies of a `depth` that are not at
/// rest finer towards their dry edges. Bodies filled to a `level` are left as they are: their
/// shores taper to zero depth already (`setup` has the numbers).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DryEdges {
    /// Width of the graded band, in spacings Δx: the spacing grows linearly with the
    /// distance from the edge and is Δx from `band` Δx on.
    #[serde(default = "default_band")]
    pub band: f64,
    /// The spacing at the edge, over Δx: cells are halved down to the first level at or
    /// below it. Default [`FINEST_1D`] in 1D, [`FINEST_2D`] in 2D.
    #[serde(default)]
    pub finest: Option<f64>,
}

/// The default finest spacing in 1D: the tip particle must hold less water than lies beyond
/// the 1 %-depth point (module doc), and at 1/4 Ritter's front fell 4.2 Δx short at
/// Δx = 0.00625 m where 1/8 put it within 0.14 Δx.
pub const FINEST_1D: f64 = 0.125;
/// The default in 2D, where a level costs four times the particles: 1/4 already put Ritter's
/// 2D front within 1.2 Δx at every Δx, with half the particles of 1/8.
pub const FINEST_2D: f64 = 0.25;

fn default_band() -> f64 {
    10.0
}

impl Default for DryEdges {
    fn default() -> Self {
        DryEdges {
            band: default_band(),
            finest: None,
        }
    }
}

impl DryEdges {
    /// The finest spacing over Δx in `dim` dimensions.
    pub fn finest(&self, dim: u8) -> f64 {
        self.finest
            .unwrap_or(if dim == 1 { FINEST_1D } else { FINEST_2D })
    }

    /// The target spacing over Δx at a distance `d` (m) from the nearest dry edge.
    pub fn fraction(&self, d: f64, dx: f64, dim: u8) -> f64 {
        (d / (self.band * dx)).clamp(self.finest(dim), 1.0)
    }

    /// How many times a lattice cell may be halved: the first level at or below the finest.
    pub fn levels(&self, dim: u8) -> u32 {
        (1.0 / self.finest(dim)).log2().ceil().max(0.0) as u32
    }

    /// How far from an edge the grading reaches (m).
    pub fn reach(&self, dx: f64) -> f64 {
        self.band * dx
    }
}

/// What lies at a point, for finding a body's dry edges.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ground {
    /// The body's own water.
    Water,
    /// Dry land the water can run onto.
    Dry,
    /// Anything else: another body's water, a wall or what lies behind it.
    Other,
}

/// The dry edges of one body: points on its outline with its water on one side and dry land
/// on the other, binned for distance queries.
pub struct EdgeMap {
    cell: f64,
    reach: f64,
    bins: HashMap<(i64, i64), Vec<[f64; 2]>>,
}

impl EdgeMap {
    /// Samples `ground` on a grid of Δx/4 (Δx/16 in 1D, on y = 0) over the box `min`–`max`
    /// widened by two grid steps, and keeps the midpoint of every pair of neighbouring
    /// samples with the body's water on one and dry land on the other. Distances are wanted
    /// up to `reach` (m).
    pub fn find(
        (min, max): ([f64; 2], [f64; 2]),
        dx: f64,
        dim: u8,
        reach: f64,
        ground: impl Fn([f64; 2]) -> Ground,
    ) -> EdgeMap {
        let g = if dim == 1 { dx / 16.0 } else { dx / 4.0 };
        let origin = [min[0] - 2.0 * g, min[1] - 2.0 * g];
        let nx = ((max[0] - min[0]) / g).ceil() as usize + 5;
        let ny = if dim == 1 {
            1
        } else {
            ((max[1] - min[1]) / g).ceil() as usize + 5
        };
        let at = |i: usize, j: usize| {
            let y = if dim == 1 {
                0.0
            } else {
                origin[1] + j as f64 * g
            };
            [origin[0] + i as f64 * g, y]
        };
        let mut state = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                state.push(ground(at(i, j)));
            }
        }
        let cell = reach.max(g);
        let mut edges = EdgeMap {
            cell,
            reach,
            bins: HashMap::new(),
        };
        let mut pair = |a: [f64; 2], sa: Ground, b: [f64; 2], sb: Ground| {
            if matches!(
                (sa, sb),
                (Ground::Water, Ground::Dry) | (Ground::Dry, Ground::Water)
            ) {
                let m = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
                edges.bins.entry(edges.key(m)).or_default().push(m);
            }
        };
        for j in 0..ny {
            for i in 0..nx {
                let s = state[j * nx + i];
                if i + 1 < nx {
                    pair(at(i, j), s, at(i + 1, j), state[j * nx + i + 1]);
                }
                if j + 1 < ny {
                    pair(at(i, j), s, at(i, j + 1), state[(j + 1) * nx + i]);
                }
            }
        }
        edges
    }

    /// A map with no dry edge.
    pub fn none() -> EdgeMap {
        EdgeMap {
            cell: 1.0,
            reach: 0.0,
            bins: HashMap::new(),
        }
    }

    fn key(&self, p: [f64; 2]) -> (i64, i64) {
        (
            (p[0] / self.cell).floor() as i64,
            (p[1] / self.cell).floor() as i64,
        )
    }

    /// True when the body has no dry edge.
    pub fn is_empty(&self) -> bool {
        self.bins.is_empty()
    }

    /// The distance from `p` to the nearest dry edge (m), or `reach` if none is nearer.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        let (cx, cy) = self.key(p);
        let mut best = self.reach;
        for ox in -1..=1 {
            for oy in -1..=1 {
                for q in self.bins.get(&(cx + ox, cy + oy)).into_iter().flatten() {
                    best = best.min((p[0] - q[0]).hypot(p[1] - q[1]));
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A strip of water on x < 2 with dry land beyond and a wall below x = 0: only the edge
    /// at x = 2 is dry, and distances to it are |x − 2| to half a grid step.
    #[test]
    fn finds_only_the_dry_edge() {
        let ground = |q: [f64; 2]| {
            if q[0] < 0.0 {
                Ground::Other
            } else if q[0] < 2.0 {
                Ground::Water
            } else {
                Ground::Dry
            }
        };
        let dx = 0.05;
        let e = EdgeMap::find(([0.0, 0.0], [2.0, 0.0]), dx, 1, 0.5, ground);
        assert!(!e.is_empty());
        for x in [1.99, 1.9, 1.7, 1.6] {
            let d = e.distance([x, 0.0]);
            assert!((d - (2.0 - x)).abs() <= dx / 32.0 + 1e-12, "x = {x}: {d}");
        }
        // Beyond the reach, and at the wall end, the reach.
        assert_eq!(e.distance([1.2, 0.0]), 0.5);
        assert_eq!(e.distance([0.01, 0.0]), 0.5);
        // The same in 2D on a 1 m wide strip open at x = 2 only.
        let e = EdgeMap::find(([0.0, 0.0], [2.0, 1.0]), dx, 2, 0.5, |q| {
            if q[1] < 0.0 || q[1] > 1.0 {
                Ground::Other
            } else {
                ground(q)
            }
        });
        for (x, y) in [(1.9, 0.5), (1.8, 0.02), (1.95, 0.98)] {
            let d = e.distance([x, y]);
            assert!((d - (2.0 - x)).abs() <= dx / 8.0 + 1e-12, "({x}, {y}): {d}");
        }
    }

    #[test]
    fn the_target_spacing_and_its_levels() {
        let g = DryEdges::default();
        assert_eq!((g.levels(1), g.levels(2)), (3, 2));
        assert_eq!(g.fraction(0.0, 0.1, 1), 0.125);
        assert_eq!(g.fraction(0.0, 0.1, 2), 0.25);
        assert!((g.fraction(0.5, 0.1, 2) - 0.5).abs() < 1e-15);
        assert_eq!(g.fraction(2.0, 0.1, 1), 1.0);
        let g = DryEdges {
            band: 10.0,
            finest: Some(0.3),
        };
        assert_eq!(g.levels(2), 2); // 1/4 is the first level at or below 0.3
    }
}
