//! Per-pass benchmarks of one step at 20 000 particles (a periodic lake, Δx = 0.05 m), so a
//! regression in one pass shows by itself: `cargo bench --bench passes`.
//!
//! Passes: neighbours (binning and reordering), height (E3 and its plain gradient), the
//! corrected difference gradient (E8–E9), forces (pressure and viscosity), the default step's
//! three walks (the fused adaptive support sweeps, the bore sensor, the balanced force walk
//! with the viscosity), walls (the wall views of a circular wall of 10⁴ segments around the
//! lake) and integrate (kick and drift); and the whole step for reference.

use criterion::{Criterion, criterion_group, criterion_main};
use shallows::bench::lake;
use shallows::step::correction::{self, Corrections};
use shallows::step::neighbours::CellGrid;
use shallows::step::{Smoothing, boundary, forces, height, integrate, pressure};
use shallows::world::outline::{Interior, clean};
use shallows::world::rest::RestLevel;
use shallows::world::terrain::Terrain;
use shallows::world::walls::Walls;
use std::hint::black_box;

const N: usize = 20_000;

fn passes(c: &mut Criterion) {
    let mut sim = lake(N, Smoothing::Fixed, Corrections::default());
    sim.step(f64::INFINITY).expect("step");
    let kernel = sim.model().kernel;
    let period = sim.model().period;
    let mut p = sim.particles().clone();
    let mut grid = CellGrid::new(kernel.support(), period);
    grid.rebuild(&mut p);
    let mut grad = vec![[0.0; 2]; p.len()];
    let mut g = c.benchmark_group("pass");
    g.sample_size(20);
    g.bench_function("neighbours", |b| b.iter(|| grid.rebuild(black_box(&mut p))));
    g.bench_function("height", |b| {
        b.iter(|| height::height_and_gradient(&grid, &kernel, None, &mut p, &mut grad))
    });
    g.bench_function("corrected_gradient", |b| {
        b.iter(|| {
            correction::gradient(
                &grid,
                &kernel,
                Corrections::default(),
                correction::Want {
                    gradient: true,
                    divergence: false,
                },
                correction::Around::default(),
                &mut p,
                &mut grad,
            )
        })
    });
    g.bench_function("forces", |b| {
        b.iter(|| {
            forces::pressure_and_slope(9.81, &grad, None, &mut p);
            let visc = forces::Viscosity {
                mu: 0.0,
                alpha: 0.005,
                beta: 0.0,
                q: 0.0,
                g: 9.81,
            };
            forces::viscosity(&grid, &kernel, visc, None, None, None, &mut p);
        })
    });
    // The default (adaptive, balanced) step's three walks: the fused support sweeps, the bore
    // sensor, and the force walk carrying pressure and viscosity.
    let l0 = kernel.support();
    let bounds = height::SupportBounds {
        min: 0.5 * l0,
        max: 4.0 * l0,
    };
    g.bench_function("support_sweeps", |b| {
        b.iter(|| {
            let walls = height::AdaptWalls::default();
            height::adapt_support(&grid, &kernel, l0, bounds, walls, 2, &mut p)
        })
    });
    grid.set_reach(&p.l);
    let mut bore = Vec::new();
    g.bench_function("bore_sensor", |b| {
        b.iter(|| forces::bore_sensor(&grid, &kernel, 9.81, None, &p, &mut bore))
    });
    let (terrain, rest) = (Terrain::Flat(0.0), RestLevel::none());
    let around = pressure::Around {
        g: 9.81,
        terrain: &terrain,
        rest: &rest,
        views: None,
        walls: None,
        repulsion: pressure::Repulsion::new(sim.model().repulsion, 0.05, 2),
    };
    let (mut href, mut coef) = (Vec::new(), Vec::new());
    pressure::coefficients(&around, &p, &mut href, &mut coef);
    let kf: Vec<_> = p.l.iter().map(|&l| kernel.factors_at(l)).collect();
    let viscous = forces::ViscousPairs {
        c: forces::Viscosity {
            mu: 0.0,
            alpha: 0.005,
            beta: 0.0,
            q: 0.0,
            g: 9.81,
        },
        bore: Some((1.0, &bore[..])),
        kernel,
        largest: None,
    };
    g.bench_function("force_walk", |b| {
        b.iter(|| {
            let inputs = pressure::ForceInputs {
                href: &href,
                coef: &coef,
                kf: &kf,
                viscous: Some(&viscous),
            };
            pressure::accelerations(&grid, &kernel, &around, inputs, &mut p)
        })
    });
    // A circular wall of 10⁴ segments just inside the lake's square: most particles are far
    // from it, as in a real domain, and the near-wall mask lets them skip the queries.
    let side = (N as f64).sqrt() * 0.05;
    let ring: Vec<[f64; 2]> = (0..10_000)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / 10_000.0;
            [
                0.5 * side * (1.0 + 0.98 * a.cos()),
                0.5 * side * (1.0 + 0.98 * a.sin()),
            ]
        })
        .collect();
    let mut walls = Walls::new(vec![clean(&ring, true, Interior::Water).expect("ring")]);
    walls.set_reach(kernel.support());
    let mut views = boundary::WallViews::default();
    let options = |mirrors| boundary::ViewOptions {
        mirrors,
        dx: 0.05,
        gamma: true,
    };
    g.bench_function("walls", |b| {
        b.iter(|| boundary::wall_views(&walls, &p, options(true), None, &mut views))
    });
    // The variational walls: the same views with the kernel mass Γ and its gradient, over
    // the ring simplified as scenes simplify their walls (Δx/20).
    let simple = walls.simplified(0.05 * 0.05);
    let mass = shallows::step::wall_mass::WallMass::new(&kernel);
    g.bench_function("walls_tables", |b| {
        b.iter(|| boundary::wall_views(&simple, &p, options(false), Some(&mass), &mut views))
    });
    g.bench_function("integrate", |b| {
        b.iter(|| {
            integrate::kick(&mut p, 1e-9);
            integrate::drift(&mut p, 1e-9);
        })
    });
    g.bench_function("step", |b| {
        b.iter(|| sim.step(sim.time() + 1e-6).expect("step"))
    });
    g.finish();
}

// Criterion's HTML plots would need a system font (plotters is built here with a bundled
// one for `shallows validate`); the numbers are what matters.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = passes
}
criterion_main!(benches);
