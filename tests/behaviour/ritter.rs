//! Dam break over a dry bed against Ritter's analytic solution (design.md §7).
use crate::common::*;
use shallows::Simulation;
use shallows::step::correction::Corrections;

/// Ritter's case with the uncorrected Lee & Han model (E3, non-difference E4).
fn ritter_lee_han(dims: u8, dx: f64, max_ratio: f64, width: f64) -> Simulation {
    let mut s = ritter_scene(dims, dx, max_ratio, width);
    s.model.corrections = Corrections::LEE_HAN;
    Simulation::from_scene(&s).unwrap()
}

#[test]
fn ritter_2d_default_corrections() {
    let mut sim = ritter(2, 0.025, 4.0, 0.5);
    sim.advance_to(0.1).unwrap();
    let e1 = ritter_error(&sim, 0.25);
    sim.advance_to(0.4).unwrap();
    let e4 = ritter_error(&sim, 0.25);
    println!("default (balanced) 2D dx=0.025: {e1:.5}, {e4:.5}");
    // Better than PySPH's 1.4 % at 0.1 s (measured 1.22 %), and within the 1 % goal by 0.4 s
    // (measured 0.74 %), as the Lee & Han baseline it equals away from rest.
    assert!(e1 < 0.014 && e4 < 0.010, "{e1} {e4}");
}

#[test]
fn ritter_1d_depth_and_front() {
    let mut sim = ritter_lee_han(1, 0.01, 32.0, 1.0);
    sim.advance_to(0.1).unwrap();
    let e1 = ritter_error(&sim, 0.0);
    let (f1, a1) = ritter_front_at(&sim, 0.0, 0.01);
    sim.advance_to(0.4).unwrap();
    let e4 = ritter_error(&sim, 0.0);
    let (f4, a4) = ritter_front_at(&sim, 0.0, 0.01);
    println!(
        "1D dx=0.01: err(0.1) = {e1:.5}, err(0.4) = {e4:.5}; front(1 % h0) {f1:.3} vs {a1:.3}, {f4:.3} vs {a4:.3}"
    );
    // PySPH's SWE-SPH reaches 1.4 % on this case; we require to do better than it.
    assert!(e1 < 0.010 && e4 < 0.010, "{e1} {e4}");
    // The 1 %-depth contour within 4 smoothing lengths (2 supports) of Ritter's.
    let l = 2.0 * 1.3 * 0.01;
    assert!(
        (f1 - a1).abs() < 2.0 * l && (f4 - a4).abs() < 2.0 * l,
        "{f1} {a1} {f4} {a4}"
    );
}

#[test]
fn ritter_1d_error_falls_with_resolution() {
    let errs: Vec<f64> = [0.02, 0.01, 0.005]
        .iter()
        .map(|&dx| {
            let mut sim = ritter_lee_han(1, dx, 32.0, 1.0);
            sim.advance_to(0.1).unwrap();
            ritter_error(&sim, 0.0)
        })
        .collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    println!("1D Ritter t = 0.1 s: errors {errs:?}, observed orders {orders:?}");
    // Each halving of Δx must cut the error by at least 15 % (order ≥ 0.23); the measured
    // orders are 0.71 and 0.72 (errors 0.90 %, 0.55 %, 0.33 %), limited by the dry-front tip.
    assert!(orders.iter().all(|&p| p > 0.23), "{orders:?}");
}

#[test]
fn ritter_2d_strip_depth_and_front() {
    let mut sim = ritter_lee_han(2, 0.025, 4.0, 0.5);
    sim.advance_to(0.1).unwrap();
    let e1 = ritter_error(&sim, 0.25);
    sim.advance_to(0.4).unwrap();
    let e4 = ritter_error(&sim, 0.25);
    let (f4, a4) = ritter_front_at(&sim, 0.25, 0.05);
    println!(
        "2D dx=0.025: err(0.1) = {e1:.5}, err(0.4) = {e4:.5}; front(5 % h0) {f4:.3} vs {a4:.3}"
    );
    // PySPH's SWE-SPH reaches 1.4 % on this case; we require to do at least as well (measured
    // 1.22 % at 0.1 s and 0.73 % at 0.4 s with the kernel normalised on the lattice; 0.76 % and
    // 0.77 % without it, whose reservoir stood 0.9 % high).
    assert!(e1 < 0.014 && e4 < 0.010, "{e1} {e4}");
    // The 5 % contour runs 0.15 m ahead of Ritter's at t = 0.4 s: the support has grown to
    // l ≈ 4 × 0.065 m there and smears the tip forward by about one support. Bound: 0.26 m.
    assert!((f4 - a4).abs() < 0.26, "{f4} {a4}");
}

#[test]
fn ritter_error_for_each_correction_mode() {
    use shallows::step::correction::Corrections;
    for (name, m) in Corrections::NAMED {
        let mut s = ritter_scene(2, 0.025, 4.0, 0.5);
        s.model.corrections = m;
        let mut sim = Simulation::from_scene(&s).unwrap();
        let r = sim.advance_to(0.1).map(|_| ritter_error(&sim, 0.25));
        let r4 = r.and_then(|e1| sim.advance_to(0.4).map(|_| (e1, ritter_error(&sim, 0.25))));
        match r4 {
            Ok((e1, e4)) => println!(
                "{name:32} Ritter 2D: {:.3} % at 0.1 s, {:.3} % at 0.4 s, {} fallbacks",
                100.0 * e1,
                100.0 * e4,
                sim.singular_fallbacks()
            ),
            Err(e) => println!("{name:32} Ritter 2D: failed: {e}"),
        }
    }
}

/// Splitting (issue 18) lets the 2D strip's front thin past the support cap: at Δx = 0.05 m
/// the fan's mean error meets the 0.7 % goal (measured 0.61 %, against 0.84 % without) and
/// the 1 %-depth front lags by 0.16 m instead of 0.26 m. Volume stays exact.
#[test]
fn ritter_2d_splitting_thins_the_front() {
    let run = |refine: bool| {
        let mut s = ritter_scene(2, 0.05, 4.0, 0.5);
        if refine {
            s.model.refinement = Some(Default::default());
        }
        let mut sim = Simulation::from_scene(&s).unwrap();
        let v0 = sim.particles().total_volume();
        sim.advance_to(0.4).unwrap();
        let (f, a) = ritter_front_at(&sim, 0.25, 0.01);
        let dv = (sim.particles().total_volume() - v0).abs() / v0;
        (ritter_error(&sim, 0.25), f - a, dv, sim)
    };
    let (e0, f0, _, plain) = run(false);
    let (e1, f1, dv, refined) = run(true);
    let stats = refined.refinement().unwrap().stats;
    println!("2D Δx = 0.05: L1 {e0:.5} → {e1:.5}, front {f0:.3} → {f1:.3} m; {stats:?}");
    assert!(stats.splits > 0 && refined.particles().len() > plain.particles().len());
    assert!(e1 < 0.007, "refined L1 {e1}");
    assert!(f1.abs() < 0.7 * f0.abs(), "front {f0} → {f1}");
    assert!(dv < 1e-13 && stats.momentum_error < 1e-13, "{dv} {stats:?}");
}

/// Generation finer towards the dry edges (issue 18, `world::dry_edges`) in the 1D channel
/// at four resolutions: the 1 %-depth front within 2 Δx of Ritter's (measured −0.90, −1.01,
/// −0.73, −0.02 Δx) and its error falling with each refinement, the fan's mean error falling
/// too (0.39, 0.20, 0.11, 0.073 %) and within the 0.7 % goal at Δx = 0.05 m. The uniform
/// lattice's front falls 6 Δx short at the finest (its tip particle holds more water than
/// lies beyond the 1 % point).
#[test]
fn ritter_1d_dry_edges_place_the_front() {
    let run = |dx: f64, graded: bool| {
        let mut s = ritter_scene(1, dx, 32.0, 1.0);
        if graded {
            s.model.dry_edges = Some(Default::default());
        }
        let mut sim = Simulation::from_scene(&s).unwrap();
        let v0 = sim.particles().total_volume();
        sim.advance_to(0.4).unwrap();
        let (f, a) = ritter_front_at(&sim, 0.0, 0.01);
        assert!((sim.particles().total_volume() - v0).abs() < 1e-13 * v0);
        (ritter_error(&sim, 0.0), (f - a) / dx)
    };
    let dxs = [0.05, 0.025, 0.0125, 0.00625];
    let graded: Vec<(f64, f64)> = dxs.iter().map(|&dx| run(dx, true)).collect();
    let (_, uniform_front) = run(0.00625, false);
    println!("graded 1D: {graded:?}; uniform front at the finest {uniform_front:.2} dx");
    assert!(graded.iter().all(|&(_, f)| f.abs() < 2.0), "{graded:?}");
    for (w, d) in graded.windows(2).zip(dxs.windows(2)) {
        assert!(w[1].0 < w[0].0, "the fan's error must fall: {graded:?}");
        assert!(
            (w[1].1 * d[1]).abs() < (w[0].1 * d[0]).abs(),
            "the front's error must fall: {graded:?}"
        );
    }
    assert!(graded[0].0 < 0.007, "{graded:?}");
    assert!(uniform_front.abs() > 2.0, "{uniform_front}");
}

/// The same in the 2D strip at Δx = 0.05 m: the fan's mean error within the 0.7 % goal
/// (measured 0.37 % against 0.85 % uniform) and the front within 2 Δx (−0.38 Δx against
/// −5.3 Δx). The particles a support or more from the dry edges are settled to the
/// depth, so the heights start flat where the levels meet (the unsettled sums stood 2.1 %
/// high at a seam), and the body holds the sums' error more water: +0.15 % measured,
/// conserved exactly from then on.
#[test]
fn ritter_2d_dry_edges_place_the_front() {
    let dx = 0.05;
    let mut s = ritter_scene(2, dx, 4.0, 0.5);
    s.model.dry_edges = Some(Default::default());
    let mut sim = Simulation::from_scene(&s).unwrap();
    let v0 = sim.particles().total_volume();
    assert!((v0 - 1.0).abs() < 3e-3, "{v0}");
    let p = sim.particles();
    let flat = (0..p.len())
        .filter(|&i| (0.3..1.7).contains(&p.x[i]))
        .map(|i| (p.h[i] - 1.0).abs())
        .fold(0.0, f64::max);
    assert!(flat < 1e-9, "{flat}");
    sim.advance_to(0.4).unwrap();
    let e = ritter_error(&sim, 0.25);
    let (f, a) = ritter_front_at(&sim, 0.25, 0.01);
    println!(
        "graded 2D dx = 0.05: L1 {e:.5}, front {:.2} dx",
        (f - a) / dx
    );
    assert!(e < 0.007, "{e}");
    assert!((f - a).abs() < 2.0 * dx, "{f} {a}");
    assert!((sim.particles().total_volume() - v0).abs() < 1e-13 * v0);
}

/// With a wider kernel as well (h = 1.5 Δx, the `graded_wide` validation mode), the graded
/// strip's error keeps falling where at h = 1.3 Δx it stops at 0.22 % in a bias of the
/// kernel's sampling: measured 0.40 and 0.17 % at Δx = 0.05 and 0.025 m (order 1.2; 0.13 %
/// at 0.0125 m, order 0.82 over the three), the fronts −0.40 and −1.65 Δx.
#[test]
fn ritter_2d_dry_edges_with_a_wider_kernel_converge() {
    let run = |dx: f64| {
        let mut s = ritter_scene(2, dx, 4.0, 0.5);
        s.model.dry_edges = Some(Default::default());
        s.model.smoothing_ratio = 1.5;
        let mut sim = Simulation::from_scene(&s).unwrap();
        sim.advance_to(0.4).unwrap();
        let (f, a) = ritter_front_at(&sim, 0.25, 0.01);
        (ritter_error(&sim, 0.25), (f - a) / dx)
    };
    let (coarse, fine) = (run(0.05), run(0.025));
    println!("graded, h = 1.5 dx: {coarse:?} -> {fine:?}");
    assert!(coarse.0 < 0.007, "{coarse:?}");
    assert!((coarse.0 / fine.0).log2() > 0.8, "{coarse:?} {fine:?}");
    assert!(
        coarse.1.abs() < 2.0 && fine.1.abs() < 2.0,
        "{coarse:?} {fine:?}"
    );
}
