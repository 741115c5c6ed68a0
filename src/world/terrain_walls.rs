//! Walls from the heightmap (design.md §4): terrain too steep for the shallow water model, or
//! above a level the water never reaches, becomes wall loops, so the boundary handler treats
//! a cliff or a dyke like any drawn wall. Gentle slopes stay in the terrain term E4b.
//!
//! The bed is sampled on a grid (the DEM's own cells by default), each sample marked by
//! f = max(|∇b| / slope, 1 + (b − above) / cell), which is ≥ 1 exactly where a criterion holds
//! and is linear in b across the level, so marching squares (the `contour` crate, with linear
//! interpolation of the crossings) puts the level's contour where b = above. Each contour ring
//! is simplified by Douglas–Peucker to a tolerance of Δx/4 by default: finer detail than a
//! quarter of a particle spacing is below what the particles resolve, and every vertex costs
//! a segment in the wall queries.
//!
//! The NODATA cells of a DEM whose scene says `nodata = "wall"` become walls the same way
//! ([`nodata_walls`]): their indicator raster is contoured, so no particle enters them.

use crate::error::{Error, Result};
use crate::geometry::Rect;
use crate::geometry::signed_area as ring_area;
use crate::geometry::simplify_ring;
use crate::world::heightmap::Nodata;
use crate::world::outline::{Interior, Wall, clean};
use crate::world::terrain::Terrain;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `[terrain_walls]` in a scene: which terrain becomes wall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainWallSpec {
    /// Bed slope |∇b| (m/m) above which the terrain is a wall.
    #[serde(default)]
    pub slope: Option<f64>,
    /// Bed elevation (m) above which the terrain is never wet and is a wall.
    #[serde(default)]
    pub above: Option<f64>,
    /// The region to sample (m). Default: a heightmap's extent; analytic terrains need one.
    #[serde(default)]
    pub region: Option<Rect>,
    /// Sample spacing (m). Default: a heightmap's cell, else Δx/2.
    #[serde(default)]
    pub cell: Option<f64>,
    /// Douglas–Peucker tolerance (m). Default Δx/4.
    #[serde(default)]
    pub tolerance: Option<f64>,
}

/// The wall loops of `spec` over `terrain`, cleaned (winding normalised, so water is on the
/// left): exterior rings of the wall region enclose land, its holes enclose water. Rings that
/// enclose less than one particle's area (Δx²) are dropped: no particle could sit in or
/// behind them. `scene` names the file in errors.
pub fn walls_from_terrain(
    spec: &TerrainWallSpec,
    terrain: &Terrain,
    dx: f64,
    scene: &Path,
) -> Result<Vec<Wall>> {
    let place = "[terrain_walls]";
    let bad = |m: String, fix: &str| Error::input(scene, place, m, fix);
    if spec.slope.is_none() && spec.above.is_none() {
        return Err(bad(
            "neither `slope` nor `above` is given, so no terrain would become wall".into(),
            "give `slope = <m/m>`, `above = <m>`, or both",
        ));
    }
    if let Some(s) = spec.slope
        && !(s.is_finite() && s > 0.0)
    {
        return Err(bad(
            format!("`slope` must be a positive number (m/m), got {s}"),
            "give the steepest bed slope the water may run over, e.g. slope = 1.0",
        ));
    }
    if let Some(a) = spec.above
        && !a.is_finite()
    {
        return Err(bad(
            format!("`above` must be finite, got {a}"),
            "give the elevation (m) the water never reaches",
        ));
    }
    let (rect, default_cell) = match (&spec.region, terrain) {
        (Some(r), Terrain::Grid(h)) => (*r, h.cell()),
        (Some(r), _) => (*r, 0.5 * dx),
        (None, Terrain::Grid(h)) => {
            let e = h.extent();
            (
                Rect {
                    min: [e[0], e[1]],
                    max: [e[2], e[3]],
                },
                h.cell(),
            )
        }
        (None, _) => {
            return Err(bad(
                "an analytic terrain has no extent to take contours over".into(),
                "give `region = { min = [x0, y0], max = [x1, y1] }`",
            ));
        }
    };
    let cell = spec.cell.unwrap_or(default_cell);
    let tol = spec.tolerance.unwrap_or(0.25 * dx);
    if !(cell.is_finite() && cell > 0.0 && tol.is_finite() && tol >= 0.0) {
        return Err(bad(
            format!("`cell` must be positive and `tolerance` non-negative, got {cell} and {tol}"),
            "give positive lengths in metres",
        ));
    }
    if !(rect.max[0] > rect.min[0] && rect.max[1] > rect.min[1]) {
        return Err(bad(
            format!("`region` is empty: min {:?}, max {:?}", rect.min, rect.max),
            "give min below and left of max",
        ));
    }
    let nx = ((rect.max[0] - rect.min[0]) / cell).round().max(2.0) as usize;
    let ny = ((rect.max[1] - rect.min[1]) / cell).round().max(2.0) as usize;
    if nx.saturating_mul(ny) > 50_000_000 {
        return Err(bad(
            format!("sampling {nx} × {ny} points is too many"),
            "give a coarser `cell`",
        ));
    }
    // Sample centres of an nx × ny grid of cells over the region.
    let (sx, sy) = (
        (rect.max[0] - rect.min[0]) / nx as f64,
        (rect.max[1] - rect.min[1]) / ny as f64,
    );
    let mut f = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = (
                rect.min[0] + (i as f64 + 0.5) * sx,
                rect.min[1] + (j as f64 + 0.5) * sy,
            );
            let mut v = f64::NEG_INFINITY;
            if let Some(s) = spec.slope {
                let g = terrain.gradient(x, y);
                v = v.max(g[0].hypot(g[1]) / s);
            }
            if let Some(a) = spec.above {
                v = v.max(1.0 + (terrain.elevation(x, y) - a) / sx.min(sy));
            }
            f.push(v);
        }
    }
    // The crate puts value (i, j) at (i + 0.5, j + 0.5) grid units; shifting the origin by
    // half a sample maps that to the sample's centre.
    let contours = contour::ContourBuilder::new(nx, ny, true)
        .x_origin(rect.min[0])
        .y_origin(rect.min[1])
        .x_step(sx)
        .y_step(sy)
        .contours(&f, &[1.0])
        .map_err(|e| bad(format!("contouring failed: {e:?}"), "check the terrain"))?;
    Ok(rings_to_walls(&contours, dx, tol))
}

/// Walls round the NODATA cells of a heightmap read with `nodata = "wall"` (none for any
/// other terrain or policy), in the heightmap's coordinates.
///
/// The indicator raster, 1 on a hole and 0 elsewhere, is contoured at 1/2 on the DEM's own
/// cells: with linear interpolation each loop runs halfway between the centre of a hole and
/// that of a valid neighbour, that is along the cell edges, cutting each corner of the
/// region by half a cell. The loops enclose land, so the boundary handler keeps particles
/// out; the filled bed under them only enters the sums of particles near the wall. Rings
/// smaller than one particle (Δx²) are dropped: no particle fits in them, and they are
/// land on the filled bed. Simplified by Douglas–Peucker to Δx/4 like the terrain walls.
pub fn nodata_walls(terrain: &Terrain, dx: f64, scene: &Path) -> Result<Vec<Wall>> {
    let Terrain::Grid(h) = terrain else {
        return Ok(Vec::new());
    };
    let Some(holes) = h.holes() else {
        return Ok(Vec::new());
    };
    if holes.policy != Nodata::Wall || !holes.mask.contains(&true) {
        return Ok(Vec::new());
    }
    let (nx, ny) = (h.nx(), h.ny());
    let o = h.origin();
    let indicator: Vec<f64> = holes
        .mask
        .iter()
        .map(|&m| if m { 1.0 } else { 0.0 })
        .collect();
    let bad = |m: String| {
        Error::input(
            scene,
            "[terrain] nodata",
            m,
            "check the DEM's NODATA cells, or use nodata = \"dry\"",
        )
    };
    let contours = contour::ContourBuilder::new(nx, ny, true)
        .x_origin(o[0])
        .y_origin(o[1])
        .x_step(h.cell())
        .y_step(h.cell())
        .contours(&indicator, &[0.5])
        .map_err(|e| bad(format!("contouring the NODATA cells failed: {e:?}")))?;
    Ok(rings_to_walls(&contours, dx, 0.25 * dx))
}

/// The rings of `contours` as cleaned walls: exteriors enclose land, holes water. Rings
/// enclosing less than Δx² are dropped, the rest simplified to `tol`.
fn rings_to_walls(contours: &[contour::Contour], dx: f64, tol: f64) -> Vec<Wall> {
    let mut walls = Vec::new();
    for c in contours {
        for poly in c.geometry() {
            let rings = std::iter::once((poly.exterior(), Interior::Land))
                .chain(poly.interiors().iter().map(|r| (r, Interior::Water)));
            for (ring, interior) in rings {
                let pts: Vec<[f64; 2]> = ring.0.iter().map(|p| [p.x, p.y]).collect();
                if ring_area(&pts).abs() < dx * dx {
                    continue;
                }
                // A ring thinner than the tolerance (a long sliver of steep bed) simplifies
                // to a line: it keeps its contoured vertices instead. A wall the program
                // made is never refused; what is wrong with it is repaired with the rest.
                let simple = simplify_ring(&pts, tol);
                if let Ok(wall) =
                    clean(&simple, true, interior).or_else(|_| clean(&pts, true, interior))
                {
                    walls.push(wall);
                }
            }
        }
    }
    walls
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(slope: Option<f64>, above: Option<f64>, region: Rect, cell: f64) -> TerrainWallSpec {
        TerrainWallSpec {
            slope,
            above,
            region: Some(region),
            cell: Some(cell),
            tolerance: None,
        }
    }

    /// A paraboloid b = z0 r²/R²: the level b = a is the circle r = R √(a/z0), and the slope
    /// |∇b| = 2 z0 r / R² = s is the circle r = s R² / (2 z0). Both contours must come out as
    /// one land-enclosing loop... of water: the wall region is outside the circle, so the
    /// circle is a hole of the wall region, a loop enclosing water, at the right radius.
    #[test]
    fn level_and_slope_contours_sit_on_the_analytic_circles() {
        let t = Terrain::Paraboloid {
            z0: 1.0,
            radius: 10.0,
            centre: [0.0, 0.0],
        };
        let region = Rect {
            min: [-10.0, -10.0],
            max: [10.0, 10.0],
        };
        let dx = 0.2;
        for (s, r_expected) in [
            (spec(None, Some(0.25), region, 0.1), 5.0),
            (spec(Some(0.12), None, region, 0.1), 6.0),
        ] {
            let walls = walls_from_terrain(&s, &t, dx, Path::new("t.toml")).unwrap();
            assert_eq!(walls.len(), 2, "the region's edge ring and the circle");
            // The circle: the wall whose vertices are nearest the centre.
            let circle = walls
                .iter()
                .min_by(|a, b| {
                    a.points[0][0]
                        .hypot(a.points[0][1])
                        .total_cmp(&b.points[0][0].hypot(b.points[0][1]))
                })
                .unwrap();
            for p in &circle.points {
                let r = p[0].hypot(p[1]);
                // Linear interpolation of a quadratic between samples 0.1 apart, then a
                // simplification to dx/4 = 0.05 (chords of a circle bow inwards).
                assert!(
                    (r - r_expected).abs() < 0.05 + 1e-3,
                    "vertex at r = {r}, expected {r_expected}"
                );
            }
            // Water inside: counter-clockwise.
            assert!(ring_area(&circle.points) > 0.0);
            // Simplified: a circle of radius 5 to 0.05 needs ~π/√(2·0.05/5) ≈ 22 vertices per
            // half-turn, far fewer than the ~300 marching-squares points.
            assert!(
                circle.points.len() < 120,
                "{} vertices",
                circle.points.len()
            );
        }
    }

    #[test]
    fn douglas_peucker_keeps_corners_and_drops_collinear_points() {
        let mut ring = Vec::new();
        for k in 0..10 {
            ring.push([k as f64 * 0.1, 0.0]);
        }
        for k in 0..10 {
            ring.push([1.0, k as f64 * 0.1]);
        }
        for k in 0..10 {
            ring.push([1.0 - k as f64 * 0.1, 1.0]);
        }
        for k in 0..10 {
            ring.push([0.0, 1.0 - k as f64 * 0.1]);
        }
        let s = simplify_ring(&ring, 1e-6);
        assert_eq!(s.len(), 4, "{s:?}");
        assert!((ring_area(&s) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn an_analytic_terrain_without_a_region_is_a_clear_error() {
        let s = TerrainWallSpec {
            slope: Some(1.0),
            above: None,
            region: None,
            cell: None,
            tolerance: None,
        };
        let e = walls_from_terrain(&s, &Terrain::Flat(0.0), 0.1, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.toml") && e.contains("region"), "{e}");
    }

    /// A 10 x 10 DEM of 1 m cells, SW corner at (1000, 2000), with NODATA on the cells
    /// `holes(i, j)`, read with `policy`.
    fn holed(policy: Nodata, holes: impl Fn(usize, usize) -> bool) -> Terrain {
        let dir = std::env::temp_dir().join(format!(
            "shallows_nodata_walls_{}_{policy:?}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let mut text =
            "ncols 10\nnrows 10\nxllcorner 1000\nyllcorner 2000\ncellsize 1\nNODATA_value -9999\n"
                .to_string();
        for r in 0..10 {
            let j = 9 - r;
            let row: Vec<&str> = (0..10)
                .map(|i| if holes(i, j) { "-9999" } else { "1" })
                .collect();
            text.push_str(&row.join(" "));
            text.push('\n');
        }
        let p = dir.join("dem.asc");
        std::fs::write(&p, text).unwrap();
        let h = crate::world::heightmap::Heightmap::from_asc_with(&p, Some(policy)).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        Terrain::Grid(h)
    }

    /// A block of 4 x 3 NODATA cells: one land loop along the block's cell edges, its four
    /// corners cut by half a cell (area 12 − 4 · 1/8 m²), in the terrain's coordinates.
    #[test]
    fn nodata_walls_run_along_the_edges_of_the_holes() {
        let block = |i: usize, j: usize| (3..=6).contains(&i) && (4..=6).contains(&j);
        let t = holed(Nodata::Wall, block);
        let walls = nodata_walls(&t, 0.5, Path::new("s.toml")).unwrap();
        assert_eq!(walls.len(), 1);
        let w = &walls[0];
        assert!(w.closed);
        // Land inside: clockwise.
        assert!((ring_area(&w.points) + 11.5).abs() < 1e-9, "{:?}", w.points);
        let (x0, y0, x1, y1) = (1003.0, 2004.0, 1007.0, 2007.0);
        for p in &w.points {
            let d = (p[0] - x0)
                .abs()
                .min((p[0] - x1).abs())
                .min((p[1] - y0).abs())
                .min((p[1] - y1).abs());
            assert!(d < 1e-9, "vertex {p:?} is off the block's edges");
        }
        // In local coordinates the walls move with the grid.
        let local =
            nodata_walls(&t.translated([1000.0, 2000.0]), 0.5, Path::new("s.toml")).unwrap();
        for (a, b) in local[0].points.iter().zip(&w.points) {
            assert!((a[0] + 1000.0 - b[0]).abs() < 1e-9 && (a[1] + 2000.0 - b[1]).abs() < 1e-9);
        }
        // "dry" makes no walls, and neither does a hole smaller than a particle.
        assert!(
            nodata_walls(&holed(Nodata::Dry, block), 0.5, Path::new("s.toml"))
                .unwrap()
                .is_empty()
        );
        let one = holed(Nodata::Wall, |i, j| (i, j) == (5, 5));
        assert!(
            nodata_walls(&one, 1.0, Path::new("s.toml"))
                .unwrap()
                .is_empty()
        );
        assert_eq!(
            nodata_walls(&one, 0.5, Path::new("s.toml")).unwrap().len(),
            1
        );
        // Holes on the DEM's edge: the loop closes along the DEM's outer edge.
        let corner = holed(Nodata::Wall, |i, j| i < 3 && j < 2);
        let walls = nodata_walls(&corner, 0.5, Path::new("s.toml")).unwrap();
        assert_eq!(walls.len(), 1);
        for p in &walls[0].points {
            assert!(
                [p[0] - 1000.0, p[0] - 1003.0, p[1] - 2000.0, p[1] - 2002.0]
                    .iter()
                    .any(|d| d.abs() < 1e-9),
                "{p:?}"
            );
        }
    }
}
