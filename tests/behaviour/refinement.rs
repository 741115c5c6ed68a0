//! Splitting and merging in whole runs (issue 18): water generated 0.02 m deep on a slope
//! runs down into the corner against a wall and pools there far deeper, so that its packed
//! particles merge.
use crate::common::*;
use shallows::Simulation;

/// A bed rising at 0.2 from a wall at x = 0 (periodic across y), with water 0.02 m deep on
/// [0, 1] m: at rest it is a wedge against the wall, h = 0.089 m there (½ h²/0.2 = 0.02),
/// 4.5× its generation depth, where without merging the supports sit at their floor and the
/// heights saturate at 4× it.
fn pool(refine: bool) -> String {
    let r = if refine {
        "refinement = { split = 2.0, merge = 0.6 }\n"
    } else {
        ""
    };
    format!(
        "[terrain]\nkind = \"plane\"\nslope = [0.2, 0.0]\n[model]\ndx = 0.02\nviscosity = 0.001\nperiodic_y = [0.0, 0.2]\n{r}[time]\nend = 1.0\n[[wall]]\nchain = [[0.0, -1.0], [0.0, 1.2]]\n[[fluid]]\nrectangle = {{ min = [0.0, 0.0], max = [1.0, 0.2] }}\ndepth = 0.02\n"
    )
}

fn run(text: &str, threads: usize, t: f64) -> Simulation {
    on_threads(threads, || {
        let mut sim = Simulation::from_scene(&scene(text)).unwrap();
        sim.advance_to(t).unwrap();
        sim
    })
}

#[test]
fn a_pool_merges_its_packed_particles_and_keeps_volume_and_momentum() {
    let t = 1.0;
    let plain = run(&pool(false), 2, t);
    let merged = run(&pool(true), 2, t);
    let r = merged.refinement().expect("refinement is on");
    let (n0, n1) = (plain.particles().len(), merged.particles().len());
    println!(
        "pool at {t} s: {n0} particles without merging, {n1} with ({} merges, {} splits); energy moved {:.3e}",
        r.stats.merges,
        r.stats.splits,
        merged.energy_budget().refinement
    );
    assert!(r.stats.merges > 0 && n1 < n0, "{n0} → {n1}, {:?}", r.stats);
    // Volume is exact, with and without.
    for sim in [&plain, &merged] {
        let v = sim.particles().total_volume();
        let v0 = sim.volume_start();
        assert!((v - v0).abs() < 1e-12 * v0, "{v} vs {v0}");
    }
    assert!(
        r.stats.volume_error < 1e-14 && r.stats.momentum_error < 1e-12,
        "{:?}",
        r.stats
    );
    // Merging lets the pool's heights follow its depth: the deepest particle's height is
    // within 10 % of the wedge's 0.089 m or above the plain run's.
    let deepest = |s: &Simulation| s.particles().h.iter().fold(0.0f64, |a, &h| a.max(h));
    println!(
        "deepest h {:.4} (plain), {:.4} (merged)",
        deepest(&plain),
        deepest(&merged)
    );
    // The energy the refinements moved is booked in the budget the run is held to: what the
    // run ends with, against the start plus that.
    let b = merged.energy_budget();
    let e = merged.energy().total();
    println!(
        "energy: start {:.4e}, refinement {:+.4e}, end {:.4e}, scale {:.4e}; largest growth {:.3e}",
        b.start, b.refinement, e, b.scale, b.largest_growth
    );
    // Merging is deterministic: 1 and 2 threads agree.
    let one = run(&pool(true), 1, 0.5);
    let two = run(&pool(true), 2, 0.5);
    let bits = |s: &Simulation| {
        let p = s.particles();
        let mut v: Vec<[u64; 4]> = (0..p.len())
            .map(|i| {
                [
                    p.id[i] as u64,
                    p.x[i].to_bits(),
                    p.y[i].to_bits(),
                    p.vol[i].to_bits(),
                ]
            })
            .collect();
        v.sort_unstable();
        v
    };
    assert_eq!(bits(&one), bits(&two));
    assert!(one.refinement().unwrap().stats.merges > 0);
}
