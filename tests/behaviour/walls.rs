//! Boundary handling for arbitrary domains (design.md §4): still water at walls, a hostile
//! basin that must not leak, a cylindrical dam break in a circular wall, and a real coastline.
use crate::common::*;
use shallows::Simulation;
use shallows::step::correction::Corrections;

fn rotate(p: [f64; 2], deg: f64, c: [f64; 2]) -> [f64; 2] {
    let (s, co) = deg.to_radians().sin_cos();
    let (x, y) = (p[0] - c[0], p[1] - c[1]);
    [c[0] + co * x - s * y, c[1] + s * x + co * y]
}

fn toml_points(pts: &[[f64; 2]]) -> String {
    let v: Vec<String> = pts
        .iter()
        .map(|p| format!("[{}, {}]", p[0], p[1]))
        .collect();
    format!("[{}]", v.join(", "))
}

/// The corners of a 3 m × 1.6 m box rotated by `deg` about its centre.
fn box_corners(deg: f64) -> Vec<[f64; 2]> {
    [[0.0, 0.0], [3.0, 0.0], [3.0, 1.6], [0.0, 1.6]]
        .iter()
        .map(|&p| rotate(p, deg, [1.5, 0.8]))
        .collect()
}

/// The box of [`box_corners`], filled with still water 0.4 m deep. The difference form gets
/// particle shifting D = 0.02 (so the lattice is relaxed against the walls while the volumes
/// are settled to the level); the balanced form needs none.
fn box_lake(deg: f64, corrections: Corrections) -> Simulation {
    let mut s = scene(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.05\n[time]\nend = 1.0\n[[wall]]\nloop = {}\n[[fluid]]\nrectangle = {{ min = [-1, -1], max = [4, 2.6] }}\nlevel = 0.4\n",
        toml_points(&box_corners(deg))
    ));
    s.model.corrections = corrections;
    if !corrections.balanced() {
        s.model.shifting = 0.02;
    }
    Simulation::from_scene(&s).unwrap()
}

/// Over particles within one support of a wall: the largest |a| / g along the straight walls
/// (farther than three supports from a corner), the largest at the corners, and the mean
/// height along the straight walls.
fn near_wall_stats(sim: &Simulation, corners: &[[f64; 2]]) -> (f64, f64, f64) {
    let p = sim.particles();
    let w = sim.walls().unwrap();
    let (mut straight, mut corner, mut hsum, mut n) = (0.0f64, 0.0f64, 0.0, 0);
    for i in 0..p.len() {
        if w.nearest([p.x[i], p.y[i]], p.l[i]).is_none() {
            continue;
        }
        let a = p.ax[i].hypot(p.ay[i]) / G;
        if corners
            .iter()
            .any(|c| (c[0] - p.x[i]).hypot(c[1] - p.y[i]) < 3.0 * p.l[i])
        {
            corner = corner.max(a);
        } else {
            straight = straight.max(a);
            hsum += p.h[i];
            n += 1;
        }
    }
    (straight, corner, hsum / n as f64)
}

/// Still water against straight walls, axis-aligned and rotated by 17° and 31°, generated
/// to the level over an axis-aligned lattice with the wall layer, in the default model (the
/// balanced form with the variational walls): every force is proportional to ψ or h − H, so
/// the water must stay at rest to round-off. Over 1000 steps (13 s, nine crossings of the box
/// by a gravity wave) max |a| / g next to the straight walls and at the corners stays below
/// 1e-10, and the near-wall heights equal the level to 1e-10.
#[test]
fn still_water_at_straight_and_rotated_walls() {
    for deg in [0.0, 17.0, 31.0] {
        let corners = box_corners(deg);
        let mut sim = box_lake(deg, Corrections::default());
        let (mut straight, mut corner) = (0.0f64, 0.0f64);
        let mut h_wall = 0.0;
        for step in 0..=1000 {
            if step % 50 == 0 {
                let (s, c, h) = near_wall_stats(&sim, &corners);
                straight = straight.max(s);
                corner = corner.max(c);
                h_wall = h;
            }
            if step < 1000 {
                sim.step(f64::INFINITY).unwrap();
            }
        }
        println!(
            "box rotated {deg}°: over 1000 steps to t = {:.1} s, max |a|/g along the straight walls {straight:.2e}, at the corners {corner:.2e}; mean h along the walls {h_wall:.12} m",
            sim.time()
        );
        assert!(
            straight < 1e-10 && corner < 1e-10,
            "rotated {deg}°: |a|/g = {straight} {corner}"
        );
        assert!((h_wall - 0.4).abs() < 1e-10, "{h_wall}");
    }
}

/// A basin with a 10⁴-segment curved side, acute corners of 15° (a convex spike into the water
/// and a concave slot out of it) and a thin wall, thinner than Δx, in the path of a dam break.
fn hostile_basin() -> String {
    let mut pts = Vec::new();
    // Lower half: a semicircle of radius 2 about (2, 2), 10⁴ segments, from (4, 2) to (0, 2)
    // through (2, 0).
    let n = 10_000;
    for k in 0..=n {
        let a = -std::f64::consts::PI * k as f64 / n as f64;
        pts.push([2.0 + 2.0 * a.cos(), 2.0 + 2.0 * a.sin()]);
    }
    // Left side up, then the top with a spike into the water (convex corner of 15°) and a slot
    // out of it (concave corner of 15°).
    let t = (7.5f64).to_radians().tan();
    pts.push([0.0, 3.0]);
    pts.push([1.2 - 1.2 * t, 3.0]);
    pts.push([1.2, 1.8]); // spike tip: 1.2 m long, 15° apex
    pts.push([1.2 + 1.2 * t, 3.0]);
    pts.push([2.8 - 0.6 * t, 3.0]);
    pts.push([2.8, 3.6]); // slot end: 0.6 m deep, 15° apex
    pts.push([2.8 + 0.6 * t, 3.0]);
    pts.push([4.0, 3.0]);
    // The loop was traced clockwise; the scene normalises its winding.
    format!(
        "[[wall]]\nloop = {}\n[[wall]]\nchain = [[2.6, 0.6], [2.6, 2.2]]\n",
        toml_points(&pts)
    )
}

#[test]
fn hostile_basin_leaks_nothing_over_ten_thousand_steps() {
    let s = scene(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.05\n[time]\nend = 100.0\n{}[[fluid]]\nrectangle = {{ min = [0.3, 1.9], max = [1.1, 2.9] }}\ndepth = 0.6\n",
        hostile_basin()
    ));
    let mut sim = Simulation::from_scene(&s).unwrap();
    let w = sim.walls().unwrap();
    // The scene's curve has 10⁴ segments; Douglas–Peucker to Δx/20 keeps what the kernel sees.
    assert!(s.wall[0].loop_.as_ref().unwrap().len() > 10_000);
    println!(
        "hostile basin: {} wall segments after simplification",
        w.segments()
    );
    assert!(w.segments() < 1_000);
    let v0 = sim.particles().total_volume();
    let n0 = sim.particles().len();
    let chain = ([2.6, 0.6], [2.6, 2.2]);
    let mut prev: Vec<[f64; 2]> = vec![[0.0; 2]; n0];
    let mut crossings = 0;
    for step in 0..10_000 {
        {
            let p = sim.particles();
            for i in 0..p.len() {
                prev[p.id[i] as usize] = [p.x[i], p.y[i]];
            }
        }
        sim.step(f64::INFINITY).unwrap();
        let p = sim.particles();
        for i in 0..p.len() {
            let (a, b) = (prev[p.id[i] as usize], [p.x[i], p.y[i]]);
            // Crossing the thin wall x = 2.6 between y = 0.6 and 2.2.
            if (a[0] - chain.0[0]) * (b[0] - chain.0[0]) < 0.0 {
                let f = (chain.0[0] - a[0]) / (b[0] - a[0]);
                let y = a[1] + f * (b[1] - a[1]);
                if y > chain.0[1] && y < chain.1[1] {
                    crossings += 1;
                }
            }
        }
        if step % 100 == 0 || step == 9_999 {
            let outside = particles_on_land(&sim);
            assert_eq!(
                outside, 0,
                "step {step}: {outside} particles outside the basin"
            );
        }
    }
    let v = sim.particles().total_volume();
    println!(
        "hostile basin: {n0} particles, 10⁴ steps to t = {:.2} s, {} wall corrections, thin-wall crossings {crossings}",
        sim.time(),
        sim.wall_corrections()
    );
    assert_eq!(sim.particles().len(), n0);
    assert!((v - v0).abs() / v0 < 1e-12);
    assert_eq!(crossings, 0);
}

/// In the default model (balanced form, variational walls, shock viscosity 1.0): front
/// 0.87 % before the wall, the reflected bore 1.60 % after (under the bore sensor that was
/// the default before, 0.99 % and 1.47 %). With no bore treatment the reflected bore is
/// round only to 28 %.
#[test]
fn cylindrical_dam_break_in_a_circular_wall_stays_round() {
    let n = 720;
    let circle: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            [a.cos(), a.sin()]
        })
        .collect();
    let column: Vec<[f64; 2]> = (0..180)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / 180.0;
            [0.5 * a.cos(), 0.5 * a.sin()]
        })
        .collect();
    let s = scene(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.02\n[time]\nend = 0.3\n[[wall]]\nloop = {}\n[[fluid]]\npolygon = {}\ndepth = 1.0\n",
        toml_points(&circle),
        toml_points(&column)
    ));
    let mut sim = Simulation::from_scene(&s).unwrap();
    // The radius of the front per 24 sectors: the 99th-percentile particle radius before the
    // water reaches the wall, and the reflected bore's mid-height radius along each sector's
    // ray after (`bore` below).
    let sectors = 24;
    let front = |sim: &Simulation| -> Vec<f64> {
        let p = sim.particles();
        (0..sectors)
            .map(|k| {
                let a0 = 2.0 * std::f64::consts::PI * k as f64 / sectors as f64;
                let mut r: Vec<f64> = (0..p.len())
                    .filter(|&i| {
                        let a = p.y[i].atan2(p.x[i]).rem_euclid(2.0 * std::f64::consts::PI);
                        (a - a0).rem_euclid(2.0 * std::f64::consts::PI)
                            < 2.0 * std::f64::consts::PI / sectors as f64
                    })
                    .map(|i| p.x[i].hypot(p.y[i]))
                    .collect();
                r.sort_by(f64::total_cmp);
                r[(r.len() as f64 * 0.99) as usize]
            })
            .collect()
    };
    // The reflected bore's radius along each sector's ray: where the depth first rises, from
    // the drained interior (r = 0.6 m) outward, past halfway to the ray's highest point. The
    // radius of the highest point itself jumps between the two humps of a sharp bore's
    // flat crest (4.3 % under the shock viscosity, whose bore is steeper, against 1.1 % under
    // the bore sensor's smoother one), so it measures the crest's shape, not its roundness.
    let bore = |sim: &Simulation| -> Vec<f64> {
        (0..sectors)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / sectors as f64;
                let h = |r: f64| sim.height_at(r * a.cos(), r * a.sin());
                let top = (0..200).map(|j| h(0.005 * j as f64)).fold(0.0, f64::max);
                let mid = 0.5 * (h(0.6) + top);
                let r = (0..400)
                    .map(|j| 0.6 + 0.001 * j as f64)
                    .find(|&r| h(r) >= mid)
                    .expect("a bore between 0.6 m and the wall");
                // A real rise, not the start of the search: the drained interior is lower.
                assert!(r > 0.6 && top > 1.5 * h(0.6), "no bore: {r} {top}");
                r
            })
            .collect()
    };
    let spread = |v: &[f64]| {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min))
            / mean
    };
    sim.advance_to(0.05).unwrap();
    let before = front(&sim);
    sim.advance_to(0.3).unwrap();
    let after = bore(&sim);
    let (sb, sa) = (spread(&before), spread(&after));
    println!(
        "cylindrical dam break: front spread {:.2} % at 0.05 s (mean r {:.3} m), reflected bore spread {:.2} % at 0.3 s (mean r {:.3} m)",
        100.0 * sb,
        before.iter().sum::<f64>() / 24.0,
        100.0 * sa,
        after.iter().sum::<f64>() / 24.0
    );
    assert!(sb < 0.02 && sa < 0.02, "{sb} {sa}");
    let p = sim.particles();
    assert!((0..p.len()).all(|i| p.x[i].hypot(p.y[i]) < 1.0));
}

/// Every scene that ships builds, and the walled ones start with every particle inside their
/// walls and clear of them: 0.2 Δx at generation (particles start 0.4 Δx from walls and
/// relaxation may bring them closer), and, for a scene whose water flows in first, the
/// balanced form's non-penetration layer (0.15 Δx), which flowing water may reach.
#[test]
fn shipped_scenes_build_with_every_particle_inside_the_walls() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let s = shallows::Scene::load(&path).unwrap();
        let mut sim = Simulation::from_scene(&s).unwrap();
        if !(s.inflow.is_empty() && s.source.is_empty()) {
            // Fed by inlets or sources, it may start empty: let the water in first (the
            // Jacksboro hydrograph has released five rows by then).
            sim.advance_to(600.0).unwrap();
        }
        let clear = if s.inflow.is_empty() && s.source.is_empty() {
            0.2
        } else {
            0.15 * (1.0 - 1e-9)
        };
        let p = sim.particles();
        assert!(p.len() > 100, "{}: {} particles", path.display(), p.len());
        if let Some(w) = sim.walls() {
            // Their geometry is valid as shipped: used as written, never repaired, so their
            // renders are what they were before the repair existed.
            assert!(
                w.repair().is_none(),
                "{}: {}",
                path.display(),
                w.repair().unwrap()
            );
            let dx = s.model.dx;
            let bad = (0..p.len())
                .filter(|&i| !w.admits([p.x[i], p.y[i]], clear * dx))
                .count();
            assert_eq!(
                bad,
                0,
                "{}: {bad} particles outside or in a wall",
                path.display()
            );
        }
        n += 1;
    }
    assert!(n >= 4, "found {n} scenes");
}

/// The mirror model is the method of images: in a rectangular box, the heights and
/// accelerations it computes must equal, to round-off, those of the box's particles
/// reflected into a periodic domain of twice the box's size with no walls at all (the exact
/// symmetric extension of still water at a straight wall and a right-angled corner). The body
/// is declared not at rest, so the balanced form is the plain variational one and the forces
/// compared are not zero.
#[test]
fn mirror_walls_equal_the_explicit_symmetric_extension() {
    use shallows::world::particles::Particles;
    let (w, h) = (20_000.0, 12_000.0);
    let s = scene(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 1000.0\nsmoothing = {{ kind = \"fixed\" }}\nwalls = \"mirror\"\n[time]\nend = 1.0\n[[wall]]\nloop = [[0, 0], [{w}, 0], [{w}, {h}], [0, {h}]]\n[[fluid]]\nrectangle = {{ min = [-5000, -5000], max = [25000, 17000] }}\nlevel = 50.0\nrest = false\n"
    ));
    let walled = Simulation::from_scene(&s).unwrap();
    let q = walled.particles();
    let n = q.len();
    let mut p = Particles::default();
    for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
        for i in 0..n {
            p.push([sx * q.x[i], sy * q.y[i]], [0.0, 0.0], q.vol[i], q.h[i]);
        }
    }
    let mut open = s.clone();
    open.wall.clear();
    open.model.periodic_x = Some([-w, w]);
    open.model.periodic_y = Some([-h, h]);
    let ext = Simulation::new(walled.terrain().clone(), p, open.model.model()).unwrap();
    let e = ext.particles();
    // The extension's first copy holds ids 0..n in the walled simulation's storage order.
    let mut at = vec![0; e.len()];
    for k in 0..e.len() {
        at[e.id[k] as usize] = k;
    }
    let (mut dh, mut da) = (0.0f64, 0.0f64);
    for (i, &k) in at.iter().enumerate().take(n) {
        assert_eq!((e.x[k], e.y[k]), (q.x[i], q.y[i]));
        dh = dh.max((e.h[k] - q.h[i]).abs() / 50.0);
        da = da.max((e.ax[k] - q.ax[i]).hypot(e.ay[k] - q.ay[i]) / G);
    }
    println!("mirror vs symmetric extension, {n} particles: |Δh|/h {dh:.1e}, |Δa|/g {da:.1e}");
    assert!(dh < 1e-12 && da < 1e-12, "{dh} {da}");
}

/// The benchmark scenes (`terrains/bench`, too large to step here) read, and the rough coast
/// builds: at Δx = 2 km its 8 628 vertices, simplified to the scene's 0.05 Δx, keep more
/// segments than the real coast's 474 and hold every particle inside the sea.
#[test]
fn benchmark_scenes_read_and_the_rough_coast_builds() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/bench");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            shallows::Scene::load(&path).unwrap();
            n += 1;
        }
    }
    assert_eq!(n, 3);
    let mut s = shallows::Scene::load(dir.join("faroe_sea_250m_rough.toml")).unwrap();
    s.model.dx = 2000.0;
    let sim = Simulation::from_scene(&s).unwrap();
    let w = sim.walls().expect("walls");
    assert!(w.segments() > 474 + 4, "{} segments", w.segments());
    let p = sim.particles();
    assert!(p.len() > 1000);
    for i in 0..p.len() {
        let at = [p.x[i], p.y[i]];
        assert!(w.contains(at), "particle {i} at {at:?} outside the sea");
    }
}
