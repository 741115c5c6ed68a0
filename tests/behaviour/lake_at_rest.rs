//! Still water over uneven terrain must stay still (design.md §3, §7): for each height model,
//! kernel gradient and pressure form, max |u| and max |η − η₀| after 2000 steps.
use crate::common::*;
use shallows::Simulation;
use shallows::step::correction::Corrections;
use shallows::world::terrain::Terrain;

/// Runs a lake at rest, filled to `level` over `region` (whose outline is dry, so the body is
/// at rest); returns (max |u| / √(g h_max), max |η − η₀| / h_max) after `steps`, or the error
/// a mode that cannot hold it stops with.
pub fn lake(
    terrain: Terrain,
    level: f64,
    region: [f64; 4],
    dx: f64,
    periodic_y: Option<[f64; 2]>,
    c: Corrections,
    steps: usize,
) -> Result<(f64, f64), String> {
    let mut spec = scene(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = {dx}\n[time]\nend = 1.0\n[[fluid]]\nrectangle = {{ min = [{}, {}], max = [{}, {}] }}\nlevel = {level}\n",
        region[0], region[1], region[2], region[3]
    ));
    spec.model.periodic_y = periodic_y;
    spec.model.corrections = c;
    let mut sim = Simulation::from_scene_over(&spec, terrain).map_err(|e| e.to_string())?;
    assert!(sim.rest_bodies()[0].at_rest, "{:?}", sim.rest_bodies());
    let hmax = sim.particles().h.iter().cloned().fold(0.0, f64::max);
    for _ in 0..steps {
        sim.step(f64::INFINITY).map_err(|e| e.to_string())?;
    }
    Ok(stillness(&sim, level, hmax))
}

/// Runs both lakes in each of `modes` for 2000 steps and prints the stillness left; asserts
/// that the default holds both at round-off. The balanced form is exactly balanced for any
/// arrangement: generation to the level leaves h − H at round-off (1e-12 relative), and every
/// force is proportional to it, so the lake stays at rest to round-off whatever the bed. The
/// other modes are not meant to pass (README, "What each correction costs and what it buys").
fn lakes_at_rest(modes: &[(&str, Corrections)]) {
    let mut default = None;
    for &(name, c) in modes {
        let (t, level, region) = valley();
        let v = lake(t, level, region, 0.05, Some([0.0, 1.0]), c, 2000);
        let (t, level, region) = bumpy_bowl();
        let b = lake(t, level, region, 0.2, None, c, 2000);
        let show = |r: &Result<(f64, f64), String>| match r {
            Ok((u, e)) => format!("|u|/c {u:.2e}  |Δη|/h {e:.2e}"),
            Err(e) => format!("stopped: {}", e.chars().take(60).collect::<String>()),
        };
        println!("{name:20} valley: {:44} bumpy DEM: {}", show(&v), show(&b));
        if c == Corrections::default() {
            default = Some((v, b));
        }
    }
    let (v, b) = default.expect("the default is among the modes");
    for (name, r) in [("valley", v), ("bumpy DEM", b)] {
        let (u, e) = r.unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            u < 1e-8 && e < 1e-8,
            "{name}: |u|/c {u:.2e}, |Δη|/h {e:.2e}"
        );
    }
}

#[test]
fn lake_at_rest_over_a_sloping_valley_and_a_bumpy_dem() {
    lakes_at_rest(&[("balanced", Corrections::default())]);
}

/// Every named mode, for the README's table (about 40 s).
#[test]
#[ignore = "the comparison of every mode; run with --release --ignored --nocapture"]
fn lake_at_rest_in_every_mode() {
    lakes_at_rest(&Corrections::NAMED);
}
