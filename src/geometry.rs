//! Plane geometry predicates, in one place: orientation, ring areas, segment distances and
//! crossings, point in ring. Walls, fluid bodies, openings, the wall handler and the region
//! repair all ask these questions; they ask them here, so that "touching counts" means the
//! same everywhere it should. Exact where the inputs are (no tolerance unless one is given):
//! walls that share a vertex share it bit for bit.

/// An axis-aligned rectangle (m).
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    /// South-west corner.
    pub min: [f64; 2],
    /// North-east corner.
    pub max: [f64; 2],
}

/// Twice the signed area of triangle (o, a, b): positive when o → a → b turns left.
#[inline]
pub fn orient(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Signed area of a closed ring (m², counter-clockwise positive); a repeated closing vertex
/// adds nothing.
pub fn signed_area(p: &[[f64; 2]]) -> f64 {
    0.5 * (0..p.len())
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % p.len()]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
}

/// The point of segment [a, b] nearest to `p`.
#[inline]
pub fn nearest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
    let len2 = ex * ex + ey * ey;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * ex, a[1] + t * ey]
}

/// The length of a periodic interval `[a, b]` (m), infinite for an axis that is not periodic.
pub fn period_length(period: Option<[f64; 2]>) -> f64 {
    period.map_or(f64::INFINITY, |[a, b]| b - a)
}

/// The minimum image of a separation `d` along an axis of period `len` (∞: not periodic), for
/// |d| < 1.5 len. Written with selects rather than branches so that it vectorises inside the
/// passes' loops.
#[inline(always)]
pub fn min_image(d: f64, len: f64) -> f64 {
    min_image_half(d, len, 0.5 * len)
}

/// [`min_image`] with the half period `half` = `len`/2 at hand (a product fewer a call).
#[inline(always)]
pub fn min_image_half(d: f64, len: f64, half: f64) -> f64 {
    if d > half {
        d - len
    } else if d < -half {
        d + len
    } else {
        d
    }
}

/// `v.floor() as i64`, the same integer for every f64 (NaN, infinities and saturation
/// included), without the call: x86-64's baseline has no rounding instruction, so `floor`
/// is a library function, which the cell walks called four times a walk.
#[inline(always)]
pub fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) > v {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// `v.ceil() as i64`, as [`floor_i64`] is the floor's.
#[inline(always)]
pub fn ceil_i64(v: f64) -> i64 {
    let t = v as i64;
    if (t as f64) < v {
        t.saturating_add(1)
    } else {
        t
    }
}

/// The larger of two numbers known not to be NaN. `f64::max` also handles NaN, at several
/// instructions a call, which in the pair loops (two supports, a kernel's clamp) was a
/// measurable part of a step; for numbers that are not NaN the result is the same.
#[inline(always)]
pub fn finite_max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// The smaller of two numbers known not to be NaN (see [`finite_max`]).
#[inline(always)]
pub fn finite_min(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// The distance from `p` to the segment [a, b] (m).
#[inline]
pub fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let q = nearest_on_segment(p, a, b);
    (p[0] - q[0]).hypot(p[1] - q[1])
}

/// The bounding box [x_min, y_min, x_max, y_max] of some points (infinite bounds, inverted,
/// for none).
pub fn bounds(points: impl IntoIterator<Item = [f64; 2]>) -> [f64; 4] {
    points.into_iter().fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, p| {
            [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ]
        },
    )
}

/// Segments ab and cd meet, ends included (collinear overlaps aside).
#[inline]
pub fn segments_meet(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    orient(a, b, c) * orient(a, b, d) <= 0.0 && orient(c, d, a) * orient(c, d, b) <= 0.0
}

/// Proper crossing of segments ab and cd: each strictly separates the other's ends.
#[inline]
pub fn segments_cross(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    orient(a, b, c) * orient(a, b, d) < 0.0 && orient(c, d, a) * orient(c, d, b) < 0.0
}

/// A point where segments ab and cd touch or cross, collinear overlaps included, if any.
pub fn segment_intersection(
    a: [f64; 2],
    b: [f64; 2],
    c: [f64; 2],
    d: [f64; 2],
) -> Option<[f64; 2]> {
    let (d1, d2, d3, d4) = (
        orient(c, d, a),
        orient(c, d, b),
        orient(a, b, c),
        orient(a, b, d),
    );
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        let t = d1 / (d1 - d2);
        return Some([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
    }
    let on = |o: [f64; 2], p: [f64; 2], q: [f64; 2], cr: f64| {
        cr == 0.0
            && q[0] >= o[0].min(p[0])
            && q[0] <= o[0].max(p[0])
            && q[1] >= o[1].min(p[1])
            && q[1] <= o[1].max(p[1])
    };
    [(c, d, a, d1), (c, d, b, d2), (a, b, c, d3), (a, b, d, d4)]
        .into_iter()
        .find(|&(o, p, q, cr)| on(o, p, q, cr))
        .map(|(_, _, q, _)| q)
}

/// Even–odd point-in-ring test (either winding; the ring's closing vertex not repeated).
pub fn point_in_ring(ring: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut inside = false;
    let mut j = ring.len() - 1;
    for i in 0..ring.len() {
        let (a, b) = (ring[i], ring[j]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
        {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// [`point_in_ring`], or `None` when `p` is within `tol` of the ring (on its boundary).
pub fn point_in_ring_strictly(ring: &[[f64; 2]], p: [f64; 2], tol: f64) -> Option<bool> {
    let n = ring.len();
    (0..n)
        .all(|i| segment_distance(p, ring[i], ring[(i + 1) % n]) > tol)
        .then(|| point_in_ring(ring, p))
}

/// A point as `(x, y)`, each in its shortest form.
pub fn xy(p: [f64; 2]) -> String {
    format!("({}, {})", p[0], p[1])
}

/// Douglas–Peucker on a closed ring (a repeated closing vertex is dropped): split at the
/// vertex farthest from the first, simplify both halves as open chains.
pub fn simplify_ring(ring: &[[f64; 2]], tol: f64) -> Vec<[f64; 2]> {
    let mut p = ring.to_vec();
    if p.len() > 1 && p[0] == p[p.len() - 1] {
        p.pop();
    }
    if p.len() < 4 || tol <= 0.0 {
        return p;
    }
    let far = (1..p.len())
        .max_by(|&a, &b| dist2(p[0], p[a]).total_cmp(&dist2(p[0], p[b])))
        .unwrap_or(p.len() / 2);
    let mut keep = vec![false; p.len() + 1];
    keep[0] = true;
    keep[far] = true;
    keep[p.len()] = true;
    let closed: Vec<[f64; 2]> = p.iter().copied().chain(std::iter::once(p[0])).collect();
    mark(&closed, 0, far, tol, &mut keep);
    mark(&closed, far, p.len(), tol, &mut keep);
    (0..p.len()).filter(|&i| keep[i]).map(|i| p[i]).collect()
}

/// Douglas–Peucker on an open chain: its ends are kept.
pub fn simplify_chain(chain: &[[f64; 2]], tol: f64) -> Vec<[f64; 2]> {
    if chain.len() < 3 || tol <= 0.0 {
        return chain.to_vec();
    }
    let mut keep = vec![false; chain.len()];
    keep[0] = true;
    keep[chain.len() - 1] = true;
    mark(chain, 0, chain.len() - 1, tol, &mut keep);
    (0..chain.len())
        .filter(|&i| keep[i])
        .map(|i| chain[i])
        .collect()
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// Marks the vertices of `p[a..=b]` that Douglas–Peucker keeps (iteratively: a contour of a
/// large DEM has rings of 10⁵ vertices, too deep to recurse over safely).
fn mark(p: &[[f64; 2]], a: usize, b: usize, tol: f64, keep: &mut [bool]) {
    let mut stack = vec![(a, b)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (pa, pb) = (p[a], p[b]);
        let (ex, ey) = (pb[0] - pa[0], pb[1] - pa[1]);
        let len2 = ex * ex + ey * ey;
        let (mut worst, mut k) = (0.0f64, a);
        for (i, &q) in p.iter().enumerate().take(b).skip(a + 1) {
            let (qx, qy) = (q[0] - pa[0], q[1] - pa[1]);
            let d2 = if len2 > 0.0 {
                let t = ((qx * ex + qy * ey) / len2).clamp(0.0, 1.0);
                (qx - t * ex).powi(2) + (qy - t * ey).powi(2)
            } else {
                qx * qx + qy * qy
            };
            if d2 > worst {
                worst = d2;
                k = i;
            }
        }
        if worst > tol * tol {
            keep[k] = true;
            stack.push((a, k));
            stack.push((k, b));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The integer floor and ceil agree with the library's on the edge cases and on random
    /// bit patterns and numbers.
    #[test]
    fn floor_and_ceil_are_the_library_ones() {
        let mut v = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.5,
            -2.5,
            1e-300,
            -1e-300,
            4503599627370495.5,
            -4503599627370495.5,
            9.3e18,
            -9.3e18,
            9.2e18,
            -9.2e18,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
        ];
        let mut next = crate::testing::uniform(1);
        for _ in 0..10_000 {
            // Bit patterns (every sign and exponent), and numbers of a cell walk's size.
            v.push(f64::from_bits((next() * 2f64.powi(64)) as u64));
            v.push((next() - 0.5) * 1e4);
        }
        for x in v {
            assert_eq!(floor_i64(x), x.floor() as i64, "floor {x:e}");
            assert_eq!(ceil_i64(x), x.ceil() as i64, "ceil {x:e}");
        }
    }

    #[test]
    fn predicates_on_a_unit_square() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(signed_area(&sq), 1.0);
        let cw: Vec<[f64; 2]> = sq.iter().rev().copied().collect();
        assert_eq!(signed_area(&cw), -1.0);
        assert!(point_in_ring(&sq, [0.5, 0.5]) && point_in_ring(&cw, [0.5, 0.5]));
        assert!(!point_in_ring(&sq, [1.5, 0.5]));
        assert_eq!(point_in_ring_strictly(&sq, [1.0, 0.5], 1e-12), None);
        assert_eq!(point_in_ring_strictly(&sq, [0.5, 0.5], 1e-12), Some(true));
        assert_eq!(segment_distance([0.5, 2.0], [0.0, 0.0], [1.0, 0.0]), 2.0);
        assert_eq!(segment_distance([3.0, 4.0], [0.0, 0.0], [0.0, 0.0]), 5.0);
        // The diagonals cross at the centre; a shared end meets but does not cross.
        let (a, b, c, d) = ([0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]);
        assert!(segments_cross(a, b, c, d) && segments_meet(a, b, c, d));
        assert_eq!(segment_intersection(a, b, c, d), Some([0.5, 0.5]));
        assert!(!segments_cross(a, b, b, c) && segments_meet(a, b, b, c));
        // A collinear overlap is reported at an end of one segment lying on the other.
        assert_eq!(
            segment_intersection([0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [3.0, 0.0]),
            Some([2.0, 0.0])
        );
        assert_eq!(
            segment_intersection([0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]),
            None
        );
    }
}
