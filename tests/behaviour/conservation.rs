//! Conservation laws and equilibria of the whole solver.
use crate::common::*;
use shallows::Simulation;

/// A periodic lake, `n`×`n` particles at spacing 0.05 m, depth 1 m, with a velocity field.
fn periodic_lake(n: usize, smoothing: &str, swirl: f64) -> Simulation {
    let len = n as f64 * 0.05;
    let mut s = scene(&format!(
        r#"
[terrain]
kind = "flat"
[model]
dx = 0.05
smoothing = {smoothing}
viscosity = 0.001
periodic_x = [0.0, {len}]
periodic_y = [0.0, {len}]
[time]
end = 1.0
[[fluid]]
rectangle = {{ min = [0.0, 0.0], max = [{len}, {len}] }}
depth = 1.0
"#
    ));
    s.fluid[0].velocity = [0.0, 0.0];
    if swirl != 0.0 {
        // Momentum is conserved pairwise by the variational E4 only; corrected forms trade
        // that for consistency.
        s.model.corrections = shallows::step::correction::Corrections::LEE_HAN;
    }
    let mut sim = Simulation::from_scene(&s).unwrap();
    if swirl != 0.0 {
        // Rebuild with a non-uniform velocity so the pair forces are exercised.
        let mut p = sim.particles().clone();
        for i in 0..p.len() {
            let (x, y) = (p.x[i], p.y[i]);
            p.u[i] = swirl * (2.0 * std::f64::consts::PI * y / len).sin();
            p.v[i] = swirl * (2.0 * std::f64::consts::PI * x / len).cos();
        }
        sim = Simulation::new(
            shallows::world::terrain::Terrain::Flat(0.0),
            p,
            s.model.model(),
        )
        .unwrap();
    }
    sim
}

#[test]
fn still_water_on_a_flat_bed_stays_at_rest() {
    for smoothing in [
        r#"{ kind = "fixed" }"#,
        r#"{ kind = "adaptive", max_ratio = 4 }"#,
    ] {
        let mut sim = periodic_lake(24, smoothing, 0.0);
        for _ in 0..1000 {
            sim.step(f64::INFINITY).unwrap();
        }
        let p = sim.particles();
        let umax = (0..p.len())
            .map(|i| p.u[i].hypot(p.v[i]))
            .fold(0.0, f64::max);
        let c = (G * 1.0f64).sqrt();
        println!("{smoothing}: max |u| after 1000 steps = {umax:.3e} m/s");
        assert!(umax < 1e-6 * c, "{smoothing}: {umax}");
    }
}

#[test]
fn volume_and_momentum_are_conserved() {
    let mut sim = periodic_lake(24, r#"{ kind = "adaptive", max_ratio = 4 }"#, 0.5);
    let momentum = |sim: &Simulation| {
        let p = sim.particles();
        let (mut mx, mut my, mut scale) = (0.0, 0.0, 0.0);
        for i in 0..p.len() {
            mx += p.vol[i] * p.u[i];
            my += p.vol[i] * p.v[i];
            scale += p.vol[i] * p.u[i].hypot(p.v[i]);
        }
        (mx, my, scale)
    };
    let v0 = sim.particles().total_volume();
    let (mx0, my0, scale) = momentum(&sim);
    sim.advance_to(0.5).unwrap();
    assert!(sim.steps() > 50);
    let (mx, my, _) = momentum(&sim);
    let dv = (sim.particles().total_volume() - v0).abs() / v0;
    let dm = (mx - mx0).hypot(my - my0) / scale;
    println!(
        "volume rel. change {dv:.2e}, momentum change / Σ V|u| = {dm:.2e} over {} steps",
        sim.steps()
    );
    assert!(dv < 1e-12);
    // Pressure (variational form) and viscosity (symmetrised) forces cancel pairwise, so
    // total momentum changes only by round-off, ~1e-16 per pair and step.
    assert!(dm < 1e-10, "{dm}");
}

#[test]
fn dam_break_volume_is_exact() {
    let mut sim = ritter(2, 0.05, 4.0, 0.5);
    let v0 = sim.particles().total_volume();
    assert!(
        (v0 - 1.0).abs() < 1e-12,
        "the column holds 2 m × 0.5 m × 1 m"
    );
    let n0 = sim.particles().len();
    sim.advance_to(0.4).unwrap();
    let v = sim.particles().total_volume();
    assert_eq!(sim.particles().len(), n0);
    assert!((v - v0).abs() / v0 < 1e-12);
    // No particle lost or duplicated by the reordering: ids are a permutation.
    let mut ids = sim.particles().id.clone();
    ids.sort();
    assert!(ids.iter().enumerate().all(|(k, &id)| id as usize == k));
}

/// A periodic lake whose particles are jittered by ±5 % of Δx: it must slosh, not blow up.
fn jittered_lake(extra: &str) -> Simulation {
    let s = scene(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.05\n{extra}periodic_x = [0.0, 1.2]\nperiodic_y = [0.0, 1.2]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = {{ min = [0, 0], max = [1.2, 1.2] }}\ndepth = 1.0\n"
    ));
    let mut p = Simulation::from_scene(&s).unwrap().particles().clone();
    let mut seed = 7u64;
    for x in p.x.iter_mut() {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        *x += 0.005 * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
    }
    Simulation::new(
        shallows::world::terrain::Terrain::Flat(0.0),
        p,
        s.model.model(),
    )
    .unwrap()
}

/// Σ V (½|u|² + ½ g h): the energy E4 is the gradient of.
fn energy(sim: &Simulation) -> f64 {
    let p = sim.particles();
    (0..p.len())
        .map(|i| p.vol[i] * (0.5 * (p.u[i] * p.u[i] + p.v[i] * p.v[i]) + 0.5 * G * p.h[i]))
        .sum()
}

#[test]
fn adaptive_lee_han_conserves_energy_on_a_jittered_lake() {
    let mut sim = jittered_lake(
        "corrections = { gradient = \"plain\", pressure = \"non_difference\" }\nartificial_viscosity = 0.0\n",
    );
    sim.step(f64::INFINITY).unwrap();
    let e0 = energy(&sim);
    for _ in 0..1000 {
        sim.step(f64::INFINITY).unwrap();
    }
    let e = energy(&sim);
    println!("adaptive Lee & Han, jittered lake: energy {e0:.6} -> {e:.6} over 1000 steps");
    // Leapfrog conserves a shadow energy; with converged supports the drift is small
    // (measured 2.5e-6 relative). With one Newton sweep a step it grew 4× in 3000 steps.
    assert!((e - e0).abs() / e0 < 1e-3, "{e0} {e}");
}

#[test]
fn default_mode_is_stable_on_a_jittered_lake() {
    let mut sim = jittered_lake("");
    let e0 = energy(&sim);
    for _ in 0..2000 {
        sim.step(f64::INFINITY).unwrap();
    }
    let p = sim.particles();
    let umax = (0..p.len())
        .map(|i| p.u[i].hypot(p.v[i]))
        .fold(0.0, f64::max);
    let e = energy(&sim);
    println!(
        "default mode, jittered lake: max |u| {umax:.2e} m/s, energy {e0:.6} -> {e:.6} after 2000 steps"
    );
    // The corrected difference form does not conserve energy; without the numerical viscosity
    // it reached 15 m/s (energy ×4) in 1000 steps. With it, the jitter's waves decay: energy
    // may not grow, and speeds stay below the jitter's potential-energy bound √(2 g δh).
    assert!(e <= e0 * (1.0 + 1e-6), "{e0} {e}");
    assert!(umax < 0.05, "{umax}");
}
