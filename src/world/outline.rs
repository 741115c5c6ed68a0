//! One wall: a cleaned polyline, closed (a loop, with what it encloses) or open (a chain, a
//! thin wall with water on both sides), and where walls cross. [`crate::world::walls`] holds
//! a scene's walls for the step's queries; [`crate::world::region`] mends walls that overlap.

use serde::{Deserialize, Serialize};

use crate::geometry::{orient, segment_intersection, signed_area};

/// What the inside of a closed loop is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interior {
    /// The loop encloses the water: a domain outline.
    Water,
    /// The loop encloses land: an island or obstacle inside the water.
    Land,
}

impl Interior {
    /// What a hole in such a loop encloses.
    pub fn other(self) -> Interior {
        match self {
            Interior::Water => Interior::Land,
            Interior::Land => Interior::Water,
        }
    }
}

/// One cleaned wall.
#[derive(Debug, Clone, PartialEq)]
pub struct Wall {
    /// Vertices (m). For a loop, the fluid is on the left of each segment.
    pub points: Vec<[f64; 2]>,
    /// Closed loop or open chain.
    pub closed: bool,
}

/// Drops repeated and degenerate vertices, normalises the winding so the fluid is on the left
/// (outline counter-clockwise, land clockwise). Errors say which vertex is at fault. A loop
/// that crosses itself so that its net area is zero (a symmetric figure-eight) is returned as
/// written, its winding meaningless: it is not degenerate but crossed, and
/// [`check_intersections`], which every scene's walls go through, says where.
pub fn clean(
    points: &[[f64; 2]],
    closed: bool,
    interior: Interior,
) -> std::result::Result<Wall, String> {
    if let Some(k) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(format!("vertex {} is not finite: {:?}", k + 1, points[k]));
    }
    let scale = points
        .iter()
        .fold(0.0f64, |m, p| m.max(p[0].abs()).max(p[1].abs()))
        .max(1.0);
    let tol = 1e-9 * scale;
    let mut pts: Vec<[f64; 2]> = Vec::with_capacity(points.len());
    for &p in points {
        if pts
            .last()
            .is_none_or(|q: &[f64; 2]| (q[0] - p[0]).hypot(q[1] - p[1]) > tol)
        {
            pts.push(p);
        }
    }
    if closed {
        while pts.len() > 1 && {
            let (a, b) = (pts[0], pts[pts.len() - 1]);
            (a[0] - b[0]).hypot(a[1] - b[1]) <= tol
        } {
            pts.pop();
        }
        if pts.len() < 3 {
            return Err(format!(
                "a loop needs at least 3 distinct vertices, found {}",
                pts.len()
            ));
        }
        let area = signed_area(&pts);
        if 2.0 * area.abs() <= tol * tol {
            if !collinear(&pts, tol) {
                let wall = Wall {
                    points: pts,
                    closed,
                };
                if find_crossing(std::slice::from_ref(&wall)).is_some() {
                    return Ok(wall);
                }
                return Err("the loop encloses no net area".into());
            }
            return Err("the loop encloses no area (all vertices collinear)".into());
        }
        let ccw = area > 0.0;
        if ccw != (interior == Interior::Water) {
            pts.reverse();
        }
    } else if pts.len() < 2 {
        return Err("a chain needs at least 2 distinct vertices".into());
    }
    Ok(Wall {
        points: pts,
        closed,
    })
}

/// True when every point lies within `tol` of one line.
fn collinear(p: &[[f64; 2]], tol: f64) -> bool {
    let o = p[0];
    let far = p.iter().copied().fold(o, |f, q| {
        if (q[0] - o[0]).hypot(q[1] - o[1]) > (f[0] - o[0]).hypot(f[1] - o[1]) {
            q
        } else {
            f
        }
    });
    let d = [far[0] - o[0], far[1] - o[1]];
    let len = d[0].hypot(d[1]);
    len <= tol
        || p.iter()
            .all(|q| (d[0] * (q[1] - o[1]) - d[1] * (q[0] - o[0])).abs() <= tol * len)
}

/// Segments of all walls, with (wall, index) labels.
pub(crate) fn all_segments(walls: &[Wall]) -> Vec<([f64; 2], [f64; 2], usize, usize)> {
    let mut v = Vec::new();
    for (w, wall) in walls.iter().enumerate() {
        let n = wall.points.len();
        let segs = if wall.closed { n } else { n - 1 };
        for k in 0..segs {
            v.push((wall.points[k], wall.points[(k + 1) % n], w, k));
        }
    }
    v
}

/// Two wall segments that cross: (wall, segment) indices, 0-based, and the crossing point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Crossing {
    pub(crate) a: (usize, usize),
    pub(crate) b: (usize, usize),
    pub(crate) point: [f64; 2],
}

/// Finds a crossing between any two segments that are not neighbours on the same wall, by a
/// sweep over x; O(n log n) plus the pairs that overlap in x.
pub fn check_intersections(walls: &[Wall]) -> std::result::Result<(), String> {
    match find_crossing(walls) {
        None => Ok(()),
        Some(Crossing {
            a: (wi, ki),
            b: (wj, kj),
            point: p,
        }) => Err(format!(
            "wall {} segment {} crosses wall {} segment {} at ({:.6}, {:.6})",
            wi + 1,
            ki + 1,
            wj + 1,
            kj + 1,
            p[0],
            p[1]
        )),
    }
}

/// The first crossing [`check_intersections`] finds, if any.
pub(crate) fn find_crossing(walls: &[Wall]) -> Option<Crossing> {
    crossings(walls, 1).into_iter().next()
}

/// Up to `limit` crossings between segments that are not neighbours on the same wall.
pub(crate) fn crossings(walls: &[Wall], limit: usize) -> Vec<Crossing> {
    let mut found = Vec::new();
    let mut segs = all_segments(walls);
    segs.sort_by(|a, b| a.0[0].min(a.1[0]).total_cmp(&b.0[0].min(b.1[0])));
    for i in 0..segs.len() {
        let (a, b, wi, ki) = segs[i];
        let xmax = a[0].max(b[0]);
        for &(c, d, wj, kj) in &segs[i + 1..] {
            if c[0].min(d[0]) > xmax {
                break;
            }
            if wi == wj {
                let n = walls[wi].points.len();
                let adjacent =
                    ki.abs_diff(kj) == 1 || (walls[wi].closed && ki.abs_diff(kj) == n - 1);
                if adjacent {
                    continue;
                }
            }
            // Two walls may meet at a shared vertex (an inlet closing a channel's open end,
            // a thin wall ending on an outline): a joint, not a crossing, unless they overlap.
            // Collinear segments from a shared vertex overlap only if they leave it on the
            // same side (the two lobes of a bow-tie meet along one line, without overlap).
            let joint = wi != wj && [a, b].iter().any(|&p| p == c || p == d) && {
                let (s, p, q) = if a == c {
                    (a, b, d)
                } else if a == d {
                    (a, b, c)
                } else if b == c {
                    (b, a, d)
                } else {
                    (b, a, c)
                };
                orient(a, b, c) != 0.0
                    || orient(a, b, d) != 0.0
                    || (p[0] - s[0]) * (q[0] - s[0]) + (p[1] - s[1]) * (q[1] - s[1]) < 0.0
            };
            if joint {
                continue;
            }
            if let Some(point) = segment_intersection(a, b, c, d) {
                found.push(Crossing {
                    a: (wi, ki),
                    b: (wj, kj),
                    point,
                });
                if found.len() >= limit {
                    return found;
                }
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2 × 1 rectangle, counter-clockwise.
    const RECTANGLE: [[f64; 2]; 4] = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]];

    fn ccw_rectangle_reversed() -> Vec<[f64; 2]> {
        RECTANGLE.iter().rev().copied().collect()
    }

    #[test]
    fn winding_is_normalised_and_duplicates_dropped() {
        let mut pts = ccw_rectangle_reversed();
        pts.insert(1, pts[0]);
        pts.push(pts[0]);
        let w = clean(&pts, true, Interior::Water).unwrap();
        assert_eq!(w.points.len(), 4);
        let area2: f64 = (0..4)
            .map(|i| {
                let (a, b) = (w.points[i], w.points[(i + 1) % 4]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        assert!(
            (area2 - 4.0).abs() < 1e-12,
            "outline made counter-clockwise: {area2}"
        );
        let island = clean(&RECTANGLE, true, Interior::Land).unwrap();
        let area2: f64 = (0..4)
            .map(|i| {
                let (a, b) = (island.points[i], island.points[(i + 1) % 4]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        assert!(
            (area2 + 4.0).abs() < 1e-12,
            "island made clockwise: {area2}"
        );
        assert!(clean(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], true, Interior::Water).is_err());
        assert!(clean(&[[0.0, 0.0], [0.0, 0.0]], false, Interior::Water).is_err());
    }

    #[test]
    fn a_figure_eight_is_a_crossing_not_a_collinear_loop() {
        // Symmetric: its two lobes cancel, so its net area is zero.
        let eight = clean(
            &[[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]],
            true,
            Interior::Water,
        )
        .unwrap();
        let e = check_intersections(&[eight]).unwrap_err();
        assert!(e.contains("(0.500000, 0.500000)"), "{e}");
        let e = clean(
            &[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]],
            true,
            Interior::Water,
        )
        .unwrap_err();
        assert!(e.contains("collinear"), "{e}");
    }

    #[test]
    fn self_intersection_is_reported_with_its_location() {
        // y = x crosses y = 3 − 1.5 x at (1.2, 1.2).
        let bow = clean(
            &[[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 3.0]],
            true,
            Interior::Water,
        )
        .unwrap();
        let e = check_intersections(&[bow]).unwrap_err();
        assert!(e.contains("(1.200000, 1.200000)"), "{e}");
        let ok = clean(&RECTANGLE, true, Interior::Water).unwrap();
        assert!(check_intersections(&[ok]).is_ok());
    }
}
