//! Building a scene's walls from a large, slightly invalid coastline: the cost a user pays
//! once per run before any water moves (`cargo bench --bench walls`).
//!
//! The coastline is a wiggly ring of 10⁵ vertices (radius 10 km, 1 % wiggles) with a second,
//! 2·10⁴-vertex ring overlapping it (a duplicated stretch of coast, as GIS merges leave
//! them), so building it goes through the repair (`world::region`): the crossing sweep, the
//! nesting, the boolean union and the ring clean-up. The same ring alone is the valid case.

use criterion::{Criterion, criterion_group, criterion_main};
use shallows::world::outline::Interior;
use shallows::world::walls::{WallSpec, Walls};
use std::hint::black_box;
use std::path::Path;

fn wiggly(n: usize, c: [f64; 2], r: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            let rr = r * (1.0 + 0.01 * (37.0 * a).sin() + 0.004 * (311.0 * a).cos());
            [c[0] + rr * a.cos(), c[1] + rr * a.sin()]
        })
        .collect()
}

fn spec(points: Vec<[f64; 2]>) -> WallSpec {
    WallSpec {
        loop_: Some(points),
        chain: None,
        file: None,
        interior: Some(Interior::Land),
        offset: [0.0, 0.0],
        scale: 1.0,
        filter: None,
    }
}

fn walls(c: &mut Criterion) {
    let coast = spec(wiggly(100_000, [0.0, 0.0], 10_000.0));
    let overlap = spec(wiggly(20_000, [9_000.0, 0.0], 2_000.0));
    let (base, scene) = (Path::new("."), Path::new("bench.toml"));
    let mut g = c.benchmark_group("walls");
    g.sample_size(10);
    g.bench_function("valid coastline, 1e5 vertices", |b| {
        b.iter(|| {
            Walls::from_specs_and(
                black_box(std::slice::from_ref(&coast)),
                Vec::new(),
                base,
                scene,
                false,
            )
            .unwrap()
        })
    });
    let both = [coast.clone(), overlap.clone()];
    let w = Walls::from_specs_and(&both, Vec::new(), base, scene, false).unwrap();
    println!("{}", w.repair().expect("the overlap is repaired"));
    g.bench_function("overlapping coastlines, 1.2e5 vertices, repaired", |b| {
        b.iter(|| Walls::from_specs_and(black_box(&both), Vec::new(), base, scene, false).unwrap())
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = walls
}
criterion_main!(benches);
