//! Dam break over a dry bed against Ritter's analytic solution (design.md §7).
mod common;
use common::*;

#[test]
fn ritter_1d_depth_and_front() {
    let mut sim = ritter(1, 0.01, 32.0, 1.0);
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
            let mut sim = ritter(1, dx, 32.0, 1.0);
            sim.advance_to(0.1).unwrap();
            ritter_error(&sim, 0.0)
        })
        .collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    println!("1D Ritter t = 0.1 s: errors {errs:?}, observed orders {orders:?}");
    // Each halving of Δx must cut the error by at least 15 % (order ≥ 0.23); the measured
    // orders are 0.67 and 0.63 (errors 0.99 %, 0.62 %, 0.40 %), limited by the dry-front tip.
    assert!(orders.iter().all(|&p| p > 0.23), "{orders:?}");
}

#[test]
fn ritter_2d_strip_depth_and_front() {
    let mut sim = ritter(2, 0.025, 4.0, 0.5);
    sim.advance_to(0.1).unwrap();
    let e1 = ritter_error(&sim, 0.25);
    sim.advance_to(0.4).unwrap();
    let e4 = ritter_error(&sim, 0.25);
    let (f4, a4) = ritter_front_at(&sim, 0.25, 0.05);
    println!(
        "2D dx=0.025: err(0.1) = {e1:.5}, err(0.4) = {e4:.5}; front(5 % h0) {f4:.3} vs {a4:.3}"
    );
    // PySPH's SWE-SPH reaches 1.4 % on this case; we require to do better than it
    // (measured: 0.75 % and 0.79 %).
    assert!(e1 < 0.010 && e4 < 0.010, "{e1} {e4}");
    // The 5 % contour runs 0.16 m ahead of Ritter's at t = 0.4 s: the support has grown to
    // l ≈ 4 × 0.065 m there and smears the tip forward by about one support. Bound: 0.26 m.
    assert!((f4 - a4).abs() < 0.26, "{f4} {a4}");
}
