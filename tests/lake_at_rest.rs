//! Still water over uneven terrain must stay still (design.md §3, §7): for each height model,
//! kernel gradient and pressure form, max |u| and max |η − η₀| after 2000 steps.
mod common;
use common::*;
use shallows::Simulation;
use shallows::step::correction::{Corrections, GradientModel, HeightModel, PressureForm};
use shallows::world::terrain::Terrain;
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
