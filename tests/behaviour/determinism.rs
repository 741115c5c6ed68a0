//! Determinism (issue 7): the same scene gives bitwise the same state on 1 and on 2 threads.
//! Every pass writes per particle and sums its neighbours in the grid's order, which the
//! binning keeps stable (a counting sort, or a sort of unique (cell, index) keys), and the
//! force walk, which evaluates a pair once for both particles, does so in blocks of particles
//! whose length depends on the particle count alone, so no floating-point sum depends on how
//! the work was split.
use crate::common::*;
use shallows::Simulation;

/// Steps a scene `steps` times on a pool of `threads` threads; returns every particle's
/// (id, x, y, u, v, h, V) in id order.
fn run(text: &str, threads: usize, steps: usize) -> Vec<[f64; 7]> {
    on_threads(threads, || {
        let mut sim = Simulation::from_scene(&scene(text)).unwrap();
        for _ in 0..steps {
            sim.step(f64::INFINITY).unwrap();
        }
        let p = sim.particles();
        let mut out: Vec<[f64; 7]> = (0..p.len())
            .map(|i| {
                [
                    p.id[i] as f64,
                    p.x[i],
                    p.y[i],
                    p.u[i],
                    p.v[i],
                    p.h[i],
                    p.vol[i],
                ]
            })
            .collect();
        out.sort_by(|a, b| a[0].total_cmp(&b[0]));
        out
    })
}

fn same_bits(a: &[[f64; 7]], b: &[[f64; 7]]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()))
}

#[test]
fn one_and_two_threads_give_bitwise_the_same_state() {
    // A 2D dam break (adaptive supports, default corrections) and the same inside walls
    // with shifting (mirror ghosts, occlusion, non-penetration).
    let open = "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.04\nperiodic_y = [0.0, 0.5]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [1.0, 0.5] }\ndepth = 1.0\n";
    let walled = "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.04\nshifting = 0.02\n[time]\nend = 1.0\n[[wall]]\nloop = [[0.0, 0.0], [2.0, 0.3], [1.8, 1.2], [0.1, 1.0]]\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [0.8, 1.2] }\ndepth = 0.5\n";
    // The same dam break with splitting and merging: the passes scan in index order.
    let refined = open.replace("[time]", "refinement = {}\n[time]");
    // Finer, and twice as long, so that the force walk has several blocks (2 500 particles,
    // blocks of 512): pairs are evaluated once across blocks, the even blocks before the odd.
    let blocks = open
        .replace("dx = 0.04", "dx = 0.02")
        .replace("max = [1.0, 0.5]", "max = [2.0, 0.5]");
    for (name, text) in [
        ("open", open),
        ("walled", walled),
        ("refined", refined.as_str()),
        ("blocks", blocks.as_str()),
    ] {
        let one = run(text, 1, 200);
        let two = run(text, 2, 200);
        assert!(
            same_bits(&one, &two),
            "{name}: 1 and 2 threads differ after 200 steps"
        );
    }
}
