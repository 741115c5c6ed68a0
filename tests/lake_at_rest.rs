//! Still water over uneven terrain must stay still (design.md §3, §7): for each height model,
//! kernel gradient and pressure form, max |u| and max |η − η₀| after 2000 steps.
mod common;
use common::*;
use shallows::Simulation;
use shallows::step::correction::{Corrections, GradientModel, HeightModel, PressureForm};
use shallows::world::terrain::{Heightmap, Terrain};
use shallows::world::{fluid, particles::Particles};

/// The modes compared, by name.
pub fn modes() -> Vec<(&'static str, Corrections)> {
    use GradientModel::*;
    use HeightModel::*;
    use PressureForm::*;
    let c = |height, gradient, pressure| Corrections {
        height,
        gradient,
        pressure,
    };
    vec![
        ("plain E3 + E4", c(Sum, Plain, NonDifference)),
        ("E4 corrected (E8)", c(Sum, Corrected, NonDifference)),
        ("difference", c(Sum, Plain, Difference)),
        ("difference corrected", c(Sum, Corrected, Difference)),
        (
            "Shepard + difference corrected",
            c(Shepard, Corrected, Difference),
        ),
        ("Shepard + plain E4", c(Shepard, Plain, NonDifference)),
    ]
}

/// A valley of two planes of slope 0.1 joined by a rounded bottom, b = 0.1 √(x² + 0.1²),
/// periodic in y, filled to η₀ = 0.15 m: the shorelines (|x| ≈ 1.5 m) lie on the planes.
/// (Without walls, a single plane cannot hold a lake.)
fn valley() -> (Terrain, f64, [f64; 4]) {
    let (nx, cell) = (81, 0.05);
    let z: Vec<f64> = (0..nx * 3)
        .map(|k| 0.1 * (-2.0 + cell * (k % nx) as f64).hypot(0.1))
        .collect();
    let hm = Heightmap::new(nx, 3, [-2.0 - 0.5 * cell, -0.5], cell, z);
    (Terrain::Grid(hm), 0.15, [-1.6, 0.0, 1.6, 1.0])
}

/// A bowl of depth 0.5 m with the relief of the shipped Jacksboro DEM (a 40 × 40 cell patch,
/// scaled to ±5 cm) on top, filled to η₀ = 0.45 m.
fn bumpy_bowl() -> (Terrain, f64, [f64; 4]) {
    let dem = Heightmap::from_asc(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/terrains/jacksboro/jacksboro_fault.asc"
    )))
    .expect("shipped DEM");
    let (n, cell) = (101, 0.1);
    let mut patch = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            // 40 DEM cells (3 km) over the 10 m bowl.
            let (dx, dy) = (dem.cell() * 0.4 * i as f64, dem.cell() * 0.4 * j as f64);
            let o = dem.origin();
            patch.push(dem.elevation(o[0] + 8000.0 + dx, o[1] + 12000.0 + dy));
        }
    }
    let mean = patch.iter().sum::<f64>() / patch.len() as f64;
    let amp = patch.iter().map(|z| (z - mean).abs()).fold(0.0, f64::max);
    let z: Vec<f64> = patch
        .iter()
        .enumerate()
        .map(|(k, zd)| {
            let (x, y) = (cell * (k % n) as f64, cell * (k / n) as f64);
            let r2 = (x - 5.0).powi(2) + (y - 5.0).powi(2);
            0.5 * r2 / 16.0 + 0.05 * (zd - mean) / amp
        })
        .collect();
    let hm = Heightmap::new(n, n, [-0.5 * cell, -0.5 * cell], cell, z);
    (Terrain::Grid(hm), 0.45, [0.0, 0.0, 10.0, 10.0])
}

/// Runs a lake at rest; returns (max |u| / √(g h_max), max |η − η₀| / h_max) after `steps`.
pub fn lake(
    terrain: Terrain,
    level: f64,
    region: [f64; 4],
    dx: f64,
    periodic_y: Option<[f64; 2]>,
    c: Corrections,
    steps: usize,
) -> (f64, f64) {
    let mut spec = scene(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = {dx}\n[time]\nend = 1.0\n[[fluid]]\nrectangle = {{ min = [{}, {}], max = [{}, {}] }}\nlevel = {level}\n",
        region[0], region[1], region[2], region[3]
    ));
    spec.model.periodic_y = periodic_y;
    spec.model.corrections = c;
    let mut p = Particles::default();
    fluid::fill(&spec.fluid[0], dx, 2, &terrain, &mut p);
    let hmax = p.h.iter().cloned().fold(0.0, f64::max);
    let targets = p.h.clone();
    let mut sim = Simulation::new(terrain, p, spec.model.model()).unwrap();
    sim.settle_volumes(&targets);
    for _ in 0..steps {
        sim.step(f64::INFINITY).unwrap();
    }
    let p = sim.particles();
    let (mut umax, mut emax) = (0.0f64, 0.0f64);
    for i in 0..p.len() {
        umax = umax.max(p.u[i].hypot(p.v[i]));
        let eta = sim.terrain().elevation(p.x[i], p.y[i]) + p.h[i];
        emax = emax.max((eta - level).abs());
    }
    (umax / (G * hmax).sqrt(), emax / hmax)
}

#[test]
fn lake_at_rest_over_a_sloping_valley_and_a_bumpy_dem() {
    let mut rows = Vec::new();
    for (name, c) in modes() {
        let (t, level, region) = valley();
        let v = lake(t, level, region, 0.05, Some([0.0, 1.0]), c, 2000);
        let (t, level, region) = bumpy_bowl();
        let b = lake(t, level, region, 0.2, None, c, 2000);
        println!(
            "{name:32} valley: |u|/c {:.2e}  |Δη|/h {:.2e}   bumpy DEM: |u|/c {:.2e}  |Δη|/h {:.2e}",
            v.0, v.1, b.0, b.1
        );
        rows.push((c, v, b));
    }
    // The corrected difference form is well balanced: a flat surface feels exactly zero force,
    // so only F1's residual (|Δη|/h ≤ 1e-4 after generation) can drive motion. That residual's
    // potential energy bounds the speed: ½u² ≤ g δη, so |u|/√(g h) ≤ √(2 · 1e-4) = 1.4e-2,
    // and |Δη|/h stays of the residual's order (bound 1e-3). Measured: 2.5e-6 / 1.2e-6 in the
    // valley, 2.1e-6 / 1.3e-6 over the DEM. The other modes are not meant to pass (README).
    let (_, v, b) = rows.iter().find(|r| r.0 == Corrections::default()).unwrap();
    for (name, (u, e)) in [("valley", v), ("bumpy DEM", b)] {
        assert!(
            *u < 1.4e-2 && *e < 1e-3,
            "{name}: |u|/c {u:.2e}, |Δη|/h {e:.2e}"
        );
    }
}
