//! Contacts between fluid bodies generated at different depths (issue 18).
//!
//! A body's particles carry the volume of its generation depth, V = d Δx^D, so where a deep
//! body meets a shallow one (Stoker's dam break: 10 m onto 2 m) the particle volumes jump
//! 5:1 across the contact. The adaptive support follows each particle's reference depth,
//! l_i = l (d_i/h_i)^{1/D}; once the water levels out at the contact the shallow body's
//! particles have supports about a fifth of their deep neighbours' (a tenth once their
//! floor l/2 holds them), too small to sample their neighbours' coarse spacing. The gather
//! sums and the forces then disagree at the contact, and a spike of about 10 % of the deep
//! depth stands there at every resolution (the `contact` column of `shallows validate`).
//!
//! Grading the shallow side's reference depths towards the deep side's, linearly over a band
//! of `band` √(d_deep/d_shallow) spacings from the contact, gives the shallow particles there
//! the supports of their deep neighbours, falling smoothly to their own. On Stoker (Δx =
//! 1.25 m, band 40) the spike falls from 8.8, 10.7 and 7.7 % to 0.45, 0.58 and 0.67 % at
//! 2:1, 5:1 and 20:1 (README, "Validation").
//! The reference depth only sets the support relation, so volume, momentum and the balanced
//! form's energy are untouched; the price is the band's larger supports (more neighbours).
//! Only contacts between different bodies are graded: within one body filled to a level the
//! depths vary smoothly and stay as generation set them.

use crate::world::particles::Particles;
use std::collections::HashMap;

/// A particle is at a contact when a particle of another body within this many spacings was
/// generated this many times deeper.
const CONTACT_REACH: f64 = 1.5;
const CONTACT_RATIO: f64 = 1.5;
/// The band widens with √(d_deep/d_shallow) up to this factor.
const MAX_WIDENING: f64 = 5.0;
/// Beyond this depth ratio the shallow side is a film (1e-6 m ahead of a 1 m dam break), not
/// a body to grade: its supports would need to grow past any cap, and graded to the cap
/// they reach its far edge (the film's heights moved 8 %, `tests/behaviour/extremes.rs`).
const FILM_RATIO: f64 = 50.0;

/// Grades the reference depths `p.depth0` of the shallower side of every contact between
/// bodies (`body[i]` is particle i's body) over `band` spacings Δx = `dx`; returns how many
/// particles changed. 0 for a scene of one body, or `band` = 0.
pub fn grade(p: &mut Particles, body: &[usize], dx: f64, band: f64) -> usize {
    if band <= 0.0 || p.is_empty() || body.iter().all(|&b| b == body[0]) {
        return 0;
    }
    let reach = CONTACT_REACH * dx;
    let near = bin((0..p.len()).map(|i| [p.x[i], p.y[i]]), reach);
    // The contact particles, with the deepest reference depth across the contact.
    let mut seeds: Vec<Seed> = Vec::new();
    for i in 0..p.len() {
        let at = [p.x[i], p.y[i]];
        let mut deepest = 0.0f64;
        candidates(&near, at, reach, |j| {
            let j = j as usize;
            if body[j] != body[i] && (at[0] - p.x[j]).hypot(at[1] - p.y[j]) < reach {
                deepest = deepest.max(p.depth0[j]);
            }
        });
        let ratio = deepest / p.depth0[i];
        if ratio > CONTACT_RATIO && ratio <= FILM_RATIO {
            seeds.push(Seed {
                at,
                own: p.depth0[i],
                deep: deepest,
            });
        }
    }
    if seeds.is_empty() {
        return 0;
    }
    // Each seed's band: `band` spacings times √(deep/shallow). The shallow side is
    // compressed at the contact by about that (Stoker: h_m/h_r = 1.45, 2.5 and 6.2 at 2:1,
    // 5:1 and 20:1), which narrows the band it was graded over.
    // (At most 5×, from 25:1 on: the band's wider supports cost across all of it.)
    let radius = |s: &Seed| band * dx * (s.deep / s.own).sqrt().min(MAX_WIDENING);
    let r_max = seeds.iter().map(radius).fold(0.0f64, f64::max);
    let cells = bin(seeds.iter().map(|s| s.at), r_max);
    let mut changed = 0;
    for i in 0..p.len() {
        let at = [p.x[i], p.y[i]];
        let own = p.depth0[i];
        let mut d = own;
        candidates(&cells, at, r_max, |k| {
            let s = &seeds[k as usize];
            let r = radius(s);
            let dist = (at[0] - s.at[0]).hypot(at[1] - s.at[1]);
            if dist < r && s.deep > own {
                // Linearly from the deep side's depth at the contact to the particle's own a
                // band away (with a fixed band of 40 spacings a geometric grading left 1.4 %
                // at 5:1, the linear one 0.96 %).
                d = d.max(s.deep + (own - s.deep) * dist / r);
            }
        });
        if d > own {
            p.depth0[i] = d;
            changed += 1;
        }
    }
    changed
}

/// A particle on the shallow side of a contact.
struct Seed {
    at: [f64; 2],
    /// Its reference depth, and the deepest across the contact (m).
    own: f64,
    deep: f64,
}

fn cell(at: [f64; 2], size: f64) -> (i64, i64) {
    ((at[0] / size).floor() as i64, (at[1] / size).floor() as i64)
}

/// The points binned in cells of side `size`, by their index.
fn bin(points: impl Iterator<Item = [f64; 2]>, size: f64) -> HashMap<(i64, i64), Vec<u32>> {
    let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
    for (k, at) in points.enumerate() {
        cells.entry(cell(at, size)).or_default().push(k as u32);
    }
    cells
}

/// Calls `f(k)` for every point k binned in the 3 × 3 cells round `at` (`cells` of side
/// `size`): all those within `size` of it, and some farther.
fn candidates(
    cells: &HashMap<(i64, i64), Vec<u32>>,
    at: [f64; 2],
    size: f64,
    mut f: impl FnMut(u32),
) {
    let (cx, cy) = cell(at, size);
    for ox in -1..=1 {
        for oy in -1..=1 {
            for &k in cells.get(&(cx + ox, cy + oy)).into_iter().flatten() {
                f(k);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two rows abutting at x = 0: 2 m deep on the right, 10 m on the left. The right row's
    /// depths fall linearly from 10 m at the contact to 2 m a band (10 √5 spacings) away; the
    /// left row and the right row beyond the band keep theirs.
    #[test]
    fn grades_the_shallow_side_linearly() {
        let mut p = Particles::default();
        let mut body = Vec::new();
        for k in -20..60 {
            let x = k as f64 + 0.5;
            let d = if k < 0 { 10.0 } else { 2.0 };
            p.push([x, 0.0], [0.0; 2], d, d);
            body.push(usize::from(k >= 0));
        }
        let n = grade(&mut p, &body, 1.0, 10.0);
        for i in 0..p.len() {
            let x = p.x[i];
            let expect = if x < 0.0 {
                10.0
            } else if x < 0.5 + 10.0 * 5f64.sqrt() {
                // The first right particle (x = 0.5) is the contact: 10 m there.
                10.0 + (2.0 - 10.0) * (x - 0.5) / (10.0 * 5f64.sqrt())
            } else {
                2.0
            };
            assert!(
                (p.depth0[i] - expect).abs() < 1e-12,
                "x = {x}: {} vs {expect}",
                p.depth0[i]
            );
        }
        assert_eq!(n, 23); // x = 0.5 … 22.5
        // One body: nothing to grade.
        let mut q = p.clone();
        let one = vec![0; q.len()];
        assert_eq!(grade(&mut q, &one, 1.0, 10.0), 0);
    }
}
