//! The reference cases (design.md §7): each builds its scene, runs it and fills a [`Row`].

use super::{Mode, Row, advance, with_mode};
use crate::analytic::{Stoker, ritter_depth, ritter_front, ritter_valid_from};
use crate::error::Result;
use crate::output::surface::Sampler;
use crate::scene::{ModelSpec, Scene};
use crate::sim::Simulation;
use crate::world::heightmap::Heightmap;
use crate::world::particles::Particles;
use crate::world::rest::RestLevel;
use crate::world::terrain::Terrain;
use std::f64::consts::PI;
use std::path::Path;

const G: f64 = 9.81;

/// Samples along a profile line: the SPH height E3 at each `x` on y = `y` against `exact`;
/// mean and largest |difference| / `scale`, and the profile itself; and the mean for the
/// depth of the reconstructed surface F2 ([`Sampler`], what renders and field files show).
/// E3 at a point between particles carries the kernel's ripple over the lattice, about
/// 0.1 % of the depth at any Δx, which floors the error in still and smooth water; F2 has no
/// ripple there but fades at a dry edge (Stoker 2:1 at Δx = 10 … 1.25 m: E3 0.48, 0.31, 0.24,
/// 0.21 %; F2 0.39, 0.18, 0.091, 0.045 %; Ritter 1D at 0.05 m: E3 0.87 %, F2 1.02 %).
fn line_errors(
    sim: &Simulation,
    xs: impl Iterator<Item = f64>,
    y: f64,
    exact: impl Fn(f64) -> f64,
    scale: f64,
    row: &mut Row,
) {
    let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
    row.profile.clear();
    let sampler = Sampler::new(sim);
    let mut surface = 0.0;
    for x in xs {
        let (h, e) = (sim.height_at(x, y), exact(x));
        surface += (sampler.at([x, y]).0 - e).abs() / scale;
        let d = (h - e).abs() / scale;
        sum += d;
        max = max.max(d);
        n += 1;
        row.profile.push([x, h, e]);
    }
    row.l1 = sum / n.max(1) as f64;
    row.l1_surface = surface / n.max(1) as f64;
    row.linf = max;
}

/// The particles' own heights against `exact` at their positions: the mean of
/// |h_i − exact(x_i)| / `scale` over the particles with `x_i` in [`from`, `to`], weighted by
/// their areas V_i/h_i (so it is a mean over the water, like the line's). E3 evaluated between
/// particles ([`line_errors`]) adds two errors of its own that do not fall with Δx: the
/// kernel's ripple over the lattice, and its normalisation on the lattice (the kernel is
/// scaled so that a lattice particle's sum is its depth, `Kernel::normalised_on_lattice`, so
/// its integral is 1/C̄: 0.991 at h = 1.3 Δx in 2D, and still water reads 0.9 % low between
/// the particles while each particle holds its depth). At the particles neither enters:
/// Stoker 2:1 at Δx = 10 … 1.25 m gives 0.35, 0.17, 0.086, 0.044 % (E3 on the line 0.47,
/// 0.30, 0.24, 0.21 %).
fn particle_errors(
    sim: &Simulation,
    from: f64,
    to: f64,
    exact: impl Fn(f64) -> f64,
    scale: f64,
) -> f64 {
    let p = sim.particles();
    let (mut sum, mut area) = (0.0, 0.0);
    for i in 0..p.len() {
        if (from..=to).contains(&p.x[i]) && p.h[i] > 0.0 {
            let a = p.vol[i] / p.h[i];
            sum += a * (p.h[i] - exact(p.x[i])).abs() / scale;
            area += a;
        }
    }
    if area > 0.0 { sum / area } else { f64::NAN }
}

fn parse(text: &str) -> Scene {
    Scene::parse(text, Path::new("validate.toml")).expect("validation scenes are well formed")
}

/// The largest x on y = `y` where the SPH height is at least `depth`, scanned back from
/// `from` in steps of `step`.
fn front_at(sim: &Simulation, y: f64, depth: f64, from: f64, step: f64) -> f64 {
    let mut x = from;
    while x > 0.0 && sim.height_at(x, y) < depth {
        x -= step;
    }
    x
}

/// Ritter: a 2 m column 1 m deep on [0, 2], dam at x₀ = 2 m, dry bed, compared at t = 0.4 s
/// on the part of the fan the column's finite length has not yet reached. The front is the
/// 1 %-depth point; Ritter's same-depth point is x₀ + 2(c₀ − √(9 g 0.01 / 4)) t.
pub fn ritter(mode: &Mode, dx: f64, dims: u8, row: &mut Row) -> Result<()> {
    let (width, periodic, max_ratio) = if dims == 1 {
        (1.0, String::new(), 32.0)
    } else {
        (0.5, "periodic_y = [0.0, 0.5]".to_string(), 4.0)
    };
    let scene = parse(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndimensions = {dims}\ndx = {dx}\nsmoothing = {{ kind = \"adaptive\", max_ratio = {max_ratio} }}\n{periodic}\n[time]\nend = 0.4\n[[fluid]]\nrectangle = {{ min = [0.0, 0.0], max = [2.0, {width}] }}\ndepth = 1.0\n"
    ));
    let mut sim = Simulation::from_scene(&with_mode(scene, mode))?;
    let t = 0.4;
    advance(&mut sim, t, row)?;
    let y = if dims == 1 { 0.0 } else { 0.25 };
    let (a, b) = (
        ritter_valid_from(t, 1.0, 2.0, 2.0, G),
        ritter_front(t, 1.0, 2.0, G),
    );
    let n = 400;
    line_errors(
        &sim,
        (0..n).map(|k| a + (b - a) * (k as f64 + 0.5) / n as f64),
        y,
        |x| ritter_depth(x, t, 1.0, 2.0, G),
        1.0,
        row,
    );
    row.l1_particles = particle_errors(&sim, a, b, |x| ritter_depth(x, t, 1.0, 2.0, G), 1.0);
    let exact = 2.0 + 2.0 * (G.sqrt() - (9.0 * G * 0.01 / 4.0).sqrt()) * t;
    row.front = front_at(&sim, y, 0.01, b + 0.5, 1e-3) - exact;
    Ok(())
}

/// Stoker: 10 m onto `hr` m (5 m: design.md §7) with the dam at 1000 m, compared over
/// [0, 2000] m at t = 50 s. The
/// water extends to −1000 m and 3000 m so that the waves from its free ends (at √(g h)) stay
/// outside the compared window until t = 50 s. The bore is where the depth crosses the mean of
/// the middle and downstream depths.
pub fn stoker(mode: &Mode, dx: f64, hr: f64, row: &mut Row) -> Result<()> {
    let scene = parse(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndimensions = 1\ndx = {dx}\n[time]\nend = 50.0\n[[fluid]]\nrectangle = {{ min = [-1000.0, 0.0], max = [1000.0, 1.0] }}\ndepth = 10.0\n[[fluid]]\nrectangle = {{ min = [1000.0, 0.0], max = [3000.0, 1.0] }}\ndepth = {hr}\n"
    ));
    let mut sim = Simulation::from_scene(&with_mode(scene, mode))?;
    let t = 50.0;
    advance(&mut sim, t, row)?;
    let s = Stoker::new(10.0, hr, 1000.0, G);
    let n = 1000;
    line_errors(
        &sim,
        (0..n).map(|k| 2000.0 * (k as f64 + 0.5) / n as f64),
        0.0,
        |x| s.depth(x, t),
        10.0,
        row,
    );
    row.l1_particles = particle_errors(&sim, 0.0, 2000.0, |x| s.depth(x, t), 10.0);
    let contact = s.x0 + s.um * t;
    let [_, tail, bore] = s.waves(t);
    let reach = contact_reach(dx, tail, contact, bore);
    row.contact = (0..=200)
        .map(|k| contact + reach * (k as f64 / 100.0 - 1.0))
        .map(|x| (sim.height_at(x, 0.0) - s.depth(x, t)).abs() / 10.0)
        .fold(0.0, f64::max);
    let shock = s.waves(t)[2];
    row.front = front_at(&sim, 0.0, 0.5 * (s.hm + s.hr), 2000.0, 0.1) - shock;
    Ok(())
}

/// How far either side of the contact its error is measured: 10 Δx, but no more than half
/// the way to the fan's tail or the bore, whose own smearing is not the contact's. At 20:1
/// the bore runs only 84 m ahead of the contact at t = 50 s, so at Δx = 10 m a window of
/// 10 Δx took the bore's error (11.8 % of h_l at the bore) for the contact's (3.1 %).
fn contact_reach(dx: f64, tail: f64, contact: f64, bore: f64) -> f64 {
    (10.0 * dx)
        .min(0.5 * (contact - tail))
        .min(0.5 * (bore - contact))
}

/// Thacker's planar oscillation (design.md §7): b = z₀ r²/R², z₀ = 10 m, R = 3000 m,
/// ζ = 1500 m. The water is a paraboloid cap over the disk of radius R centred at
/// ζ(cos ωt, −sin ωt), moving rigidly at u = −ζω sin ωt, v = −ζω cos ωt; after one period
/// T = 2π/ω it is back where it started. The volume-weighted centroid and mean velocity are
/// compared with the analytic ones, the depth at each particle with the analytic depth.
///
/// With `rest`, the balanced form measures pressure against that rest level (m) everywhere.
pub fn thacker(mode: &Mode, dx: f64, rest: Option<f64>, row: &mut Row) -> Result<()> {
    let (z0, r, zeta) = (10.0, 3000.0, 1500.0);
    let omega = (2.0 * G * z0).sqrt() / r;
    let period = 2.0 * PI / omega;
    let depth = |x: f64, y: f64, t: f64| {
        let (cx, cy) = (zeta * (omega * t).cos(), -zeta * (omega * t).sin());
        (z0 / (r * r)) * (r * r - (x - cx).powi(2) - (y - cy).powi(2))
    };
    let terrain = Terrain::Paraboloid {
        z0,
        radius: r,
        centre: [0.0, 0.0],
    };
    // A hexagonal lattice of area dx² per particle over the wet disk at t = 0.
    let a = dx * (2.0 / 3f64.sqrt()).sqrt();
    let row_gap = 0.5 * 3f64.sqrt() * a;
    let mut p = Particles::default();
    let (nx, ny) = ((r / a).ceil() as i64 + 1, (r / row_gap).ceil() as i64 + 1);
    for j in -ny..=ny {
        for i in -nx..=nx {
            let x = zeta + a * (i as f64 + 0.5 * (j.rem_euclid(2)) as f64);
            let y = row_gap * j as f64;
            let d = depth(x, y, 0.0);
            if d > 1e-3 * z0 {
                p.push([x, y], [0.0, -zeta * omega], d * dx * dx, d);
            }
        }
    }
    let targets: Vec<f64> = p.h.clone();
    let mut spec = ModelSpec {
        dx,
        ..ModelSpec::default()
    };
    mode.apply(&mut spec);
    let rest = rest.map_or(RestLevel::none(), RestLevel::uniform);
    let mut sim = Simulation::with_rest(terrain, None, rest, p, spec.model())?;
    sim.settle_volumes(&targets);
    advance(&mut sim, period, row)?;
    let t = sim.time();
    let p = sim.particles();
    let (mut v, mut cx, mut cy, mut mu, mut mv) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut sum, mut max, mut rmax) = (0.0, 0.0f64, 0.0f64);
    let (ax, ay) = (zeta * (omega * t).cos(), -zeta * (omega * t).sin());
    for i in 0..p.len() {
        v += p.vol[i];
        cx += p.vol[i] * p.x[i];
        cy += p.vol[i] * p.y[i];
        mu += p.vol[i] * p.u[i];
        mv += p.vol[i] * p.v[i];
        let e = (p.h[i] - depth(p.x[i], p.y[i], t).max(0.0)).abs() / z0;
        sum += e;
        max = max.max(e);
        rmax = rmax.max((p.x[i] - ax).hypot(p.y[i] - ay));
    }
    row.l1 = sum / p.len() as f64;
    row.linf = max;
    row.front = rmax - r;
    row.centroid = (cx / v - ax).hypot(cy / v - ay) / zeta;
    let (ua, va) = (
        -zeta * omega * (omega * t).sin(),
        -zeta * omega * (omega * t).cos(),
    );
    let d = (mv / v).atan2(mu / v) - va.atan2(ua);
    row.phase = d.sin().atan2(d.cos()).abs();
    row.profile = (0..400)
        .map(|k| {
            let x = ax - 1.1 * r + 2.2 * r * (k as f64 + 0.5) / 400.0;
            [x, sim.height_at(x, ay), depth(x, ay, t).max(0.0)]
        })
        .collect();
    Ok(())
}

/// The beds of the 1D lakes at rest.
#[derive(Debug, Clone, Copy)]
pub enum Bed {
    /// b = max(0, 0.2 − 0.05 (x − 10)²) (m), immersed under η₀ = 0.5 m.
    Hump,
    /// b = 0.2 m on [6, 14), 0 elsewhere: two vertical steps (one DEM cell of 5 cm wide).
    Step,
}

/// A periodic 1D channel [0, 20) m filled to η₀ = 0.5 m over `bed`, generated to the level
/// (F1), run for 10 s; the errors are |η − η₀| / η₀ over the particles at the end, the front
/// column holds max |u| / √(g h).
pub fn lake_1d(mode: &Mode, dx: f64, bed: Bed, row: &mut Row) -> Result<()> {
    let cell = 0.05;
    let nx = (20.0 / cell) as usize;
    let z: Vec<f64> = (0..nx * 3)
        .map(|k| {
            let x = cell * (k % nx) as f64;
            match bed {
                Bed::Hump => (0.2 - 0.05 * (x - 10.0).powi(2)).max(0.0),
                Bed::Step => {
                    if (6.0..14.0).contains(&x) {
                        0.2
                    } else {
                        0.0
                    }
                }
            }
        })
        .collect();
    let terrain = Terrain::Grid(Heightmap::new(nx, 3, [-0.5 * cell, -1.5 * cell], cell, z));
    let scene = parse(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndimensions = 1\ndx = {dx}\nperiodic_x = [0.0, 20.0]\n[time]\nend = 10.0\n[[fluid]]\nrectangle = {{ min = [0.0, 0.0], max = [20.0, 1.0] }}\nlevel = 0.5\n"
    ));
    let mut sim = Simulation::from_scene_over(&with_mode(scene, mode), terrain)?;
    advance(&mut sim, 10.0, row)?;
    still_water_errors(&sim, 0.5, row);
    row.profile = (0..400)
        .map(|k| {
            let x = 20.0 * (k as f64 + 0.5) / 400.0;
            let b = sim.terrain().elevation(x, 0.0);
            [x, b + sim.height_at(x, 0.0), 0.5]
        })
        .collect();
    Ok(())
}

/// Still water inside the 3 m × 1.6 m box of the wall tests rotated by 17°, over a bed of
/// bumps ±4 cm (b = 0.02 (sin 2πx/1.1 + cos 2πy/0.7)), filled to η₀ = 0.4 m and run for 5 s;
/// the forms other than the balanced one with particle shifting D = 0.02, which they need
/// beside walls (README, "Particle shifting").
pub fn lake_bumpy_walls(mode: &Mode, dx: f64, row: &mut Row) -> Result<()> {
    let cell = 0.025;
    let (nx, ny) = (200, 140);
    let origin = [-1.0, -1.0];
    let z: Vec<f64> = (0..nx * ny)
        .map(|k| {
            let x = origin[0] + cell * (k % nx) as f64;
            let y = origin[1] + cell * (k / nx) as f64;
            0.02 * ((2.0 * PI * x / 1.1).sin() + (2.0 * PI * y / 0.7).cos())
        })
        .collect();
    let terrain = Terrain::Grid(Heightmap::new(
        nx,
        ny,
        [origin[0] - 0.5 * cell, origin[1] - 0.5 * cell],
        cell,
        z,
    ));
    let scene = parse(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = {dx}\nshifting = {}\n[time]\nend = 5.0\n[[wall]]\nloop = [[0.30, -0.40], [3.17, 0.47], [2.70, 2.00], [-0.17, 1.13]]\n[[fluid]]\nrectangle = {{ min = [-1, -1], max = [4, 2.4] }}\nlevel = 0.4\n",
        if mode.corrections.balanced() {
            0.0
        } else {
            0.02
        }
    ));
    let mut sim = Simulation::from_scene_over(&with_mode(scene, mode), terrain)?;
    advance(&mut sim, 5.0, row)?;
    still_water_errors(&sim, 0.4, row);
    Ok(())
}

fn still_water_errors(sim: &Simulation, level: f64, row: &mut Row) {
    let p = sim.particles();
    let (mut sum, mut max, mut umax) = (0.0, 0.0f64, 0.0f64);
    for i in 0..p.len() {
        let eta = sim.terrain().elevation(p.x[i], p.y[i]) + p.h[i];
        let e = (eta - level).abs() / level;
        sum += e;
        max = max.max(e);
        umax = umax.max(p.u[i].hypot(p.v[i]) / (G * p.h[i].max(1e-12)).sqrt());
    }
    row.l1 = sum / p.len().max(1) as f64;
    row.linf = max;
    row.front = umax;
}

/// The cylindrical dam break of issue 4: a column r = 0.5 m, h = 1 m, inside a circular wall
/// of radius 1 m (256 segments). The exact solution is axisymmetric, so the errors are the
/// departures from the run's own azimuthal mean, over 24 radii × 64 angles at t = 0.3 s
/// (after the reflection); the front column is the spread (max − min)/mean of the front
/// radius over 24 sectors at t = 0.05 s, before the front reaches the wall (the
/// 99th-percentile particle radius of each sector, as in the wall tests).
pub fn cylindrical(mode: &Mode, dx: f64, row: &mut Row) -> Result<()> {
    let ring = |radius: f64, n: usize| {
        let pts: Vec<String> = (0..n)
            .map(|k| {
                let a = 2.0 * PI * k as f64 / n as f64;
                format!("[{:.6}, {:.6}]", radius * a.cos(), radius * a.sin())
            })
            .collect();
        format!("[{}]", pts.join(", "))
    };
    let scene = parse(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = {dx}\n[time]\nend = 0.3\n[[wall]]\nloop = {}\n[[fluid]]\npolygon = {}\ndepth = 1.0\n",
        ring(1.0, 256),
        ring(0.5, 128)
    ));
    let mut sim = Simulation::from_scene(&with_mode(scene, mode))?;
    advance(&mut sim, 0.05, row)?;
    // The front per sector: the 99th-percentile particle radius in each of 24 sectors.
    let sectors = 24;
    let p = sim.particles();
    let mut by_sector: Vec<Vec<f64>> = vec![Vec::new(); sectors];
    for i in 0..p.len() {
        let a = p.y[i].atan2(p.x[i]).rem_euclid(2.0 * PI);
        let k = ((a / (2.0 * PI) * sectors as f64) as usize).min(sectors - 1);
        by_sector[k].push(p.x[i].hypot(p.y[i]));
    }
    let radii: Vec<f64> = by_sector
        .iter_mut()
        .map(|r| {
            r.sort_by(f64::total_cmp);
            r.get((r.len() as f64 * 0.99) as usize)
                .copied()
                .unwrap_or(0.0)
        })
        .collect();
    let mean = radii.iter().sum::<f64>() / sectors as f64;
    let spread = radii.iter().cloned().fold(0.0, f64::max)
        - radii.iter().cloned().fold(f64::INFINITY, f64::min);
    let angles = 64;
    advance(&mut sim, 0.3, row)?;
    row.front = spread / mean;
    let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
    row.profile.clear();
    for k in 0..24 {
        let r = 0.95 * (k as f64 + 0.5) / 24.0;
        let h: Vec<f64> = (0..angles)
            .map(|m| {
                let a = 2.0 * PI * m as f64 / angles as f64;
                sim.height_at(r * a.cos(), r * a.sin())
            })
            .collect();
        let mean = h.iter().sum::<f64>() / angles as f64;
        for &hk in &h {
            let d = (hk - mean).abs();
            sum += d;
            max = max.max(d);
            n += 1;
        }
        row.profile.push([r, h[0], mean]);
    }
    row.l1 = sum / n as f64;
    row.linf = max;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The window stops halfway to the bore: at 20:1 the bore is 84.4 m ahead of the contact
    /// at t = 50 s, at 2:1 184.9 m (Stoker's solution, `analytic::Stoker`).
    #[test]
    fn the_contact_window_keeps_off_the_bore() {
        for (hr, gap) in [(0.5, 84.38), (5.0, 321.7)] {
            let s = Stoker::new(10.0, hr, 1000.0, G);
            let [_, tail, bore] = s.waves(50.0);
            let contact = s.x0 + s.um * 50.0;
            assert!(((bore - contact) - gap).abs() < 0.1, "{}", bore - contact);
            let reach = contact_reach(10.0, tail, contact, bore);
            assert!(reach <= 0.5 * (bore - contact) + 1e-12);
            assert!(reach <= 100.0);
            assert!(contact + reach < bore && contact - reach > tail);
        }
        // Where the waves are far, it is 10 Δx.
        assert_eq!(contact_reach(1.25, 0.0, 1000.0, 2000.0), 12.5);
    }
}
