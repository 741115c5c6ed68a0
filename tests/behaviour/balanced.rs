//! The balanced pressure form's acceptance (issue 14): still water stays still beside any wall
//! and over any bed, energy is conserved with a non-negative internal energy, and a wave among
//! real islands keeps its energy and its particles apart.
//!
//! Each case runs a few thousand steps here; the same cases at 10⁵ steps (2·10⁴ for the
//! hump) are the ignored tests below, run with `cargo test --release --test behaviour balanced:: --
//! --ignored --nocapture` (their numbers are in README, "Still water").
use crate::common::*;
use shallows::Simulation;

/// Still-water scenes, each filled to its level with an outline that is dry or walled, so
/// that the body is at rest: (name, scene text with `{dx}` for the spacing, the spacing).
fn still_scenes() -> Vec<(&'static str, String, f64)> {
    let ring = |c: [f64; 2], r: f64, n: usize| {
        let v: Vec<String> = (0..n)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                format!("[{:.6}, {:.6}]", c[0] + r * a.cos(), c[1] + r * a.sin())
            })
            .collect();
        format!("[{}]", v.join(", "))
    };
    let faroe = |dx: f64| {
        format!(
            "[terrain]\nkind = \"flat\"\n[model]\ndx = {dx}\n[time]\nend = 1.0\n[[wall]]\nfile = \"{}/terrains/faroe/faroe_islands.json\"\n[[wall]]\nloop = [[-50000, -85000], [35000, -85000], [35000, 45000], [-50000, 45000]]\n[[fluid]]\nrectangle = {{ min = [-50000, -85000], max = [35000, 45000] }}\nlevel = 50.0\n",
            env!("CARGO_MANIFEST_DIR")
        )
    };
    vec![
        (
            "64-gon island in a bowl",
            format!(
                "[terrain]\nkind = \"paraboloid\"\nz0 = 1.0\nradius = 10.0\n[model]\ndx = 0.25\n[time]\nend = 1.0\n[[wall]]\nloop = {}\ninterior = \"land\"\n[[fluid]]\nrectangle = {{ min = [-8, -8], max = [8, 8] }}\nlevel = 0.5\n",
                ring([1.0, 0.5], 2.0, 64)
            ),
            0.25,
        ),
        (
            "square island in a bowl",
            "[terrain]\nkind = \"paraboloid\"\nz0 = 1.0\nradius = 10.0\n[model]\ndx = 0.25\n[time]\nend = 1.0\n[[wall]]\nloop = [[-2.1, -1.3], [0.9, -1.9], [1.5, 1.1], [-1.5, 1.7]]\ninterior = \"land\"\n[[fluid]]\nrectangle = { min = [-8, -8], max = [8, 8] }\nlevel = 0.5\n".to_string(),
            0.25,
        ),
        (
            "hostile basin filled still",
            format!(
                "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.05\n[time]\nend = 1.0\n{}[[fluid]]\nrectangle = {{ min = [-1, -1], max = [5, 4] }}\nlevel = 0.5\n",
                hostile_basin()
            ),
            0.05,
        ),
        (
            "lake on the Jacksboro relief inside [terrain_walls]",
            format!(
                "[terrain]\nkind = \"heightmap\"\nfile = \"{}/terrains/jacksboro/jacksboro_fault.asc\"\n[model]\ndx = 30.0\n[time]\nend = 1.0\n[terrain_walls]\nabove = 330.0\nregion = {{ min = [18300, 14400], max = [21600, 17500] }}\n[[fluid]]\nrectangle = {{ min = [18750, 14850], max = [21150, 17025] }}\nlevel = 326.0\n",
                env!("CARGO_MANIFEST_DIR")
            ),
            30.0,
        ),
        ("Faroe coast, Δx = 1 km", faroe(1000.0), 1000.0),
        ("Faroe coast, Δx = 500 m", faroe(500.0), 500.0),
    ]
}

/// The hostile basin of `tests/behaviour/walls.rs`: a semicircle of 10⁴ segments, a 15° spike into the
/// water and a 15° slot out of it, and a thin wall.
fn hostile_basin() -> String {
    let mut pts = Vec::new();
    let n = 10_000;
    for k in 0..=n {
        let a = -std::f64::consts::PI * k as f64 / n as f64;
        pts.push(format!(
            "[{}, {}]",
            2.0 + 2.0 * a.cos(),
            2.0 + 2.0 * a.sin()
        ));
    }
    let t = (7.5f64).to_radians().tan();
    for p in [
        [0.0, 3.0],
        [1.2 - 1.2 * t, 3.0],
        [1.2, 1.8],
        [1.2 + 1.2 * t, 3.0],
        [2.8 - 0.6 * t, 3.0],
        [2.8, 3.6],
        [2.8 + 0.6 * t, 3.0],
        [4.0, 3.0],
    ] {
        pts.push(format!("[{}, {}]", p[0], p[1]));
    }
    format!(
        "[[wall]]\nloop = [{}]\n[[wall]]\nchain = [[2.6, 0.6], [2.6, 2.2]]\n",
        pts.join(", ")
    )
}

/// Runs every still scene for `steps` (all but the finest Faroe one when `all` is false),
/// checking max |u|/c₀ and max |η − η₀|/h₀ every `steps / 20` steps against `bound`, and
/// that the worst of the second half is no worse than a hundred times the first's (no
/// growth trend beyond round-off).
fn still_water_holds(steps: usize, all: bool, bound: f64) {
    for (name, text, _dx) in still_scenes() {
        if !all && name.contains("500 m") {
            continue;
        }
        let s = scene(&text);
        let level = s.fluid[0].level.unwrap();
        let t0 = std::time::Instant::now();
        let mut sim = Simulation::from_scene(&s).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            sim.rest_bodies()[0].at_rest,
            "{name}: {:?}",
            sim.rest_bodies()
        );
        let setup = t0.elapsed().as_secs_f64();
        let f = *sim.fill_report();
        let h0 = sim.particles().h.iter().cloned().fold(0.0, f64::max);
        let (mut first, mut second) = ((0.0f64, 0.0f64), (0.0f64, 0.0f64));
        let every = (steps / 20).max(1);
        let t1 = std::time::Instant::now();
        for k in 0..=steps {
            if k % every == 0 {
                let (u, e) = stillness(&sim, level, h0);
                let half = if 2 * k <= steps {
                    &mut first
                } else {
                    &mut second
                };
                *half = (half.0.max(u), half.1.max(e));
                assert!(
                    u <= bound && e <= bound,
                    "{name}: step {k}: |u|/c {u:.2e}, |Δη|/h {e:.2e}"
                );
            }
            if k < steps {
                sim.step(f64::INFINITY)
                    .unwrap_or_else(|e| panic!("{name}: {e}"));
            }
        }
        let run = t1.elapsed().as_secs_f64();
        let v = sim.body_volumes()[0].clone();
        println!(
            "{name}: {} particles, generation {:.1e} ({} iterations, {} removed, {setup:.2} s), Σ V / region {:+.2} %; {steps} steps to t = {:.4e} s in {run:.1} s: max |u|/c {:.1e} / {:.1e}, |Δη|/h {:.1e} / {:.1e} (first / second half)",
            sim.particles().len(),
            f.mismatch,
            f.krylov,
            f.removed,
            100.0 * (v.particles / v.region - 1.0),
            sim.time(),
            first.0,
            second.0,
            first.1,
            second.1
        );
        assert!(f.mismatch < 1e-10, "{name}: generation {}", f.mismatch);
        // Round-off wanders; it must not grow.
        assert!(
            second.0 <= 100.0 * first.0.max(1e-15) && second.1 <= 100.0 * first.1.max(1e-15),
            "{name}: growing"
        );
    }
}

/// The CI length: 600 steps of every still scene but the 500 m Faroe one (covered by the
/// release run), at most 1e-8 throughout (measured: round-off, 1e-14, the same over 1500).
#[test]
fn still_water_beside_walls_islands_and_coasts() {
    still_water_holds(600, false, 1e-8);
}

/// The acceptance length: 10⁵ steps of every still scene.
#[test]
#[ignore = "long: 10⁵ steps of six scenes (about 3 h on 2 cores); run with --release --ignored"]
fn still_water_beside_walls_islands_and_coasts_for_1e5_steps() {
    still_water_holds(100_000, true, 1e-8);
}

/// Sets random velocities of magnitude `fraction` · c₀ (a fixed seed) on every particle.
fn stir(sim: &mut Simulation, fraction: f64, h0: f64) {
    let mut seed = 99u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let c = fraction * (G * h0).sqrt();
    sim.set_velocities(|_, _| {
        let a = 2.0 * std::f64::consts::PI * rnd();
        [c * a.cos(), c * a.sin()]
    });
}

/// Perturbed rest: the bowl with a square island, every particle given a random velocity of
/// 1e-3 c₀. With every viscosity off the energy is conserved and the internal energy is
/// non-negative, so the kinetic energy can never exceed the initial total energy; with the
/// default viscosity it decays.
fn perturbed_rest(steps: usize) {
    let (name, text, _) = still_scenes().swap_remove(1);
    let mut inviscid = scene(&text);
    inviscid.model.artificial_viscosity = 0.0;
    inviscid.model.shock_viscosity = Some(0.0);
    for (label, s) in [
        ("no viscosity", inviscid),
        ("default viscosity", scene(&text)),
    ] {
        let viscous = label.starts_with("default");
        let mut sim = Simulation::from_scene(&s).unwrap();
        let h0 = sim.particles().h.iter().cloned().fold(0.0, f64::max);
        stir(&mut sim, 1e-3, h0);
        let e0 = sim.energy();
        let total0 = e0.total();
        let (mut ke_max, mut drift) = (0.0f64, 0.0f64);
        for k in 1..=steps {
            sim.step(f64::INFINITY).unwrap();
            if k % 50 == 0 {
                let e = sim.energy();
                ke_max = ke_max.max(e.kinetic);
                drift = drift.max((e.total() - total0).abs() / total0);
                assert!(
                    e.internal >= -1e-12 * total0,
                    "{label}: internal {}",
                    e.internal
                );
            }
        }
        let e = sim.energy();
        println!(
            "{name}, stirred at 1e-3 c, {label}: {steps} steps to t = {:.1} s; kinetic {:.3e} → {:.3e} (largest {:.3e}, initial total {:.3e}), total energy drift {drift:.1e}",
            sim.time(),
            e0.kinetic,
            e.kinetic,
            ke_max,
            total0
        );
        if viscous {
            assert!(
                e.kinetic < 0.5 * e0.kinetic,
                "{label}: {} {}",
                e.kinetic,
                e0.kinetic
            );
            assert!(e.total() < total0, "{label}");
        } else {
            // KE ≤ KE + E' = E_total(0) up to the integrator's bounded error.
            assert!(
                ke_max <= total0 * (1.0 + 1e-3),
                "{label}: {ke_max} > {total0}"
            );
            // The beach's lightest particles move fastest; the energy holds to 1 % there.
            assert!(drift < 1e-2, "{label}: drift {drift}");
        }
    }
}

#[test]
fn perturbed_rest_never_gains_energy() {
    perturbed_rest(1500);
}

#[test]
#[ignore = "long: 10⁵ steps; run with --release --ignored"]
fn perturbed_rest_never_gains_energy_for_1e5_steps() {
    perturbed_rest(100_000);
}

/// A Gaussian hump 5 m high (0.1 of the depth) and 5 km wide among the Faroe islands at
/// Δx = 1 km, every viscosity off: the total energy stays within 1e-3 of its start, no two
/// particles come closer than 0.3 Δx, and none is ever on land. At CFL 0.1: the leapfrog's
/// own energy error at the default 0.25 is 4e-3 on this wave (the same without islands).
fn hump_among_the_faroes(steps: usize) {
    let text = format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 1000.0\ncfl = 0.1\nartificial_viscosity = 0.0\nshock_viscosity = 0.0\n[time]\nend = 1.0\n[[wall]]\nfile = \"{}/terrains/faroe/faroe_islands.json\"\n[[wall]]\nloop = [[-50000, -85000], [35000, -85000], [35000, 45000], [-50000, 45000]]\n[[fluid]]\nrectangle = {{ min = [-50000, -85000], max = [35000, 45000] }}\nlevel = 50.0\nhump = {{ at = [-15000, -25000], radius = 5000.0, height = 5.0 }}\n",
        env!("CARGO_MANIFEST_DIR")
    );
    let s = scene(&text);
    let mut sim = Simulation::from_scene(&s).unwrap();
    assert!(sim.rest_bodies()[0].at_rest);
    let e0 = sim.energy().total();
    let dx = s.model.dx;
    let (mut drift, mut closest, mut umax) = (0.0f64, f64::INFINITY, 0.0f64);
    for k in 1..=steps {
        sim.step(f64::INFINITY).unwrap();
        if k % 100 == 0 || k == steps {
            let e = sim.energy().total();
            drift = drift.max((e - e0).abs() / e0);
            let p = sim.particles();
            let w = sim.walls().unwrap();
            for i in 0..p.len() {
                assert!(w.contains([p.x[i], p.y[i]]), "particle {} on land", p.id[i]);
                umax = umax.max(p.u[i].hypot(p.v[i]));
                sim.for_each_particle_near(p.x[i], p.y[i], |j, r2| {
                    if j != i {
                        closest = closest.min(r2.sqrt());
                    }
                });
            }
        }
    }
    println!(
        "hump among the Faroe islands: {} particles, {steps} steps to t = {:.0} s, max |u| {umax:.3} m/s, energy drift {drift:.2e} of {e0:.4e}, closest pair {:.3} Δx",
        sim.particles().len(),
        sim.time(),
        closest / dx
    );
    assert!(drift <= 1e-3, "drift {drift}");
    assert!(closest >= 0.3 * dx, "closest {}", closest / dx);
}

#[test]
fn a_hump_among_the_faroe_islands_keeps_its_energy() {
    hump_among_the_faroes(1500);
}

#[test]
#[ignore = "long: 2·10⁴ steps (about 8 min); run with --release --ignored"]
fn a_hump_among_the_faroe_islands_keeps_its_energy_for_2e4_steps() {
    hump_among_the_faroes(20_000);
}
