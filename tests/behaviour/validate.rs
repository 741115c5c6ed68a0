//! The validation suite's quick subset (`shallows validate --quick`): every case in the
//! default mode (the balanced form), the corrected difference form and Lee & Han, at the
//! cheap resolutions, each error asserted against its analytic reference with the bound it
//! meets here and the reason for that bound.
use shallows::validate::{self, Case, Row};

fn row<'a>(rows: &'a [Row], case: Case, mode: &str, dx: f64) -> &'a Row {
    rows.iter()
        .find(|r| r.case == case && r.mode == mode && (r.dx - dx).abs() < 1e-12)
        .unwrap_or_else(|| panic!("no run of {} {mode} at {dx}", case.name()))
}

#[test]
fn quick_validation_meets_its_bounds() {
    let jobs = validate::suite(true);
    let rows = validate::run_suite(&jobs, |k, n, r| {
        println!(
            "[{k}/{n}] {} {} dx = {}: L1 {:.3e}, L∞ {:.3e}, front {:.3e}, centroid {:.3e}, phase {:.3e}, {}",
            r.case.name(),
            r.mode,
            r.dx,
            r.l1,
            r.linf,
            r.front,
            r.centroid,
            r.phase,
            r.status
        )
    });
    // Every run completes, and the particles carry their volumes exactly (no particle is
    // created or removed, and volumes only change in generation).
    for r in &rows {
        assert_eq!(r.status, "ok", "{} {} {}", r.case.name(), r.mode, r.dx);
        assert!(
            r.volume_error < 1e-12,
            "{} {}",
            r.case.name(),
            r.volume_error
        );
        assert!(r.particles > 0 && r.steps > 0 && r.particle_steps_per_s > 0.0);
    }

    // Ritter (analytic fan): the mean error falls with Δx. Measured 0.87 % → 0.46 % (default)
    // and 0.91 % → 0.49 % (Lee & Han) from Δx = 0.05 to 0.025 m; an order of at least 0.5 is
    // asserted (measured 0.93), and the error within 2 % at 0.05 m.
    for mode in ["default", "lee_han"] {
        let (a, b) = (
            row(&rows, Case::Ritter1d, mode, 0.05),
            row(&rows, Case::Ritter1d, mode, 0.025),
        );
        assert!(a.l1 < 0.02, "{mode} {}", a.l1);
        assert!((a.l1 / b.l1).log2() > 0.5, "{mode} {} {}", a.l1, b.l1);
    }
    // The 1 %-depth front: the default's (a variational form, which pushes a free edge out)
    // within one support (2.6 Δx) of Ritter's. The difference form's lags, because its thin
    // edge has to drain before it feels a slope (−0.35 m at Δx = 0.05 m, −0.20 m at 0.025 m):
    // the lag must shrink with Δx.
    let d = row(&rows, Case::Ritter1d, "default", 0.025);
    assert!(d.front.abs() < 2.6 * 0.025, "{}", d.front);
    let (a, b) = (
        row(&rows, Case::Ritter1d, "difference", 0.05),
        row(&rows, Case::Ritter1d, "difference", 0.025),
    );
    assert!(
        b.front.abs() < 0.7 * a.front.abs(),
        "{} {}",
        a.front,
        b.front
    );
    // Ritter in 2D at Δx = 0.05 m: the goal of 1.0 % (measured 0.84 %; PySPH 1.4 %).
    let d = row(&rows, Case::Ritter2d, "default", 0.05);
    assert!(d.l1 < 0.010, "{}", d.l1);

    // Stoker (analytic middle state and bore) at depth ratios 2:1, 5:1 and 20:1: the default's
    // bore viscosity removes the post-bore oscillations (measured 0.36 %, 0.38 %, 0.41 % at
    // Δx = 5 m, against 1.6 %, 6.9 %, 2.8 % for the difference form without it), the error
    // falls from Δx = 10 m to 5 m, and the bore sits within 2 supports of Stoker's.
    for case in [Case::Stoker, Case::Stoker5, Case::Stoker20] {
        let (coarse, d) = (
            row(&rows, case, "default", 10.0),
            row(&rows, case, "default", 5.0),
        );
        let diff = row(&rows, case, "difference", 5.0);
        assert!(
            d.l1 < 0.006 && d.l1 < coarse.l1,
            "{} {} {}",
            case.name(),
            d.l1,
            coarse.l1
        );
        assert!(d.l1 < 0.5 * diff.l1, "{} {} {}", case.name(), d.l1, diff.l1);
        // The contact between the two bodies (particle volumes 2:1, 5:1, 20:1), graded over
        // 40 √ratio spacings: within the 2 % goal (measured 0.45, 0.52, 0.79 % at 5 m; 8.8 to
        // 10.7 % with `contact_band = 0`, at every Δx).
        assert!(d.contact < 0.02, "{} contact {}", case.name(), d.contact);
        // The reconstructed surface F2 converges at order about 1 (no lattice ripple).
        assert!(
            d.l1_surface < 0.7 * coarse.l1_surface,
            "{} F2 {} → {}",
            case.name(),
            coarse.l1_surface,
            d.l1_surface
        );
        // So do the particles' own heights, at first order (Stoker 2:1 measured 0.35 % at
        // 10 m and 0.17 % at 5 m): a halving of Δx must take at least a third off.
        assert!(
            d.l1_particles < 0.67 * coarse.l1_particles && d.l1_particles < d.l1,
            "{} particles {} → {} (E3 on the line {})",
            case.name(),
            coarse.l1_particles,
            d.l1_particles,
            d.l1
        );
        assert!(
            d.front.abs() < 2.0 * 2.6 * 5.0,
            "{} {}",
            case.name(),
            d.front
        );
    }

    // Thacker (analytic rigid oscillation, a moving shoreline with run-up and drawdown): no
    // rest level, so the default is the plain variational form; after one period its centroid
    // is within the goal of 2 % of ζ by far (measured 4.7e-5) and its velocity in phase. The
    // corrected difference form is exact for the planar surface and has the smaller depth
    // error (7.8e-5 against 7.4e-4).
    let d = row(&rows, Case::Thacker, "default", 150.0);
    let diff = row(&rows, Case::Thacker, "difference", 150.0);
    assert!(
        d.centroid < 0.02 && d.phase < 0.02,
        "{} {}",
        d.centroid,
        d.phase
    );
    assert!(d.l1 < 2e-3 && diff.l1 < d.l1, "{} {}", d.l1, diff.l1);

    // Lakes at rest over the hump and over vertical steps (η₀ exact): the balanced form holds
    // them to round-off (goal 1e-8; measured 1.3e-13 and 3.3e-15 at Δx = 0.2 m); Lee & Han is
    // not well balanced (4.8e-2, 0.58).
    for case in [Case::LakeHump, Case::LakeStep] {
        for dx in [0.2, 0.1] {
            let d = row(&rows, case, "default", dx);
            let lh = row(&rows, case, "lee_han", dx);
            assert!(
                d.linf < 1e-8 && d.front < 1e-8,
                "{} {} {}",
                case.name(),
                d.linf,
                d.front
            );
            assert!(lh.linf > 1e-3, "{} {}", case.name(), lh.linf);
        }
    }

    // Inside walls cut at 17° over bumps, for 5 s: the balanced form holds it to round-off
    // (goal 1e-8); the difference form with shifting does not (2.4e-4), Lee & Han less (8.3e-3).
    let d = row(&rows, Case::LakeBumpyWalls, "default", 0.1);
    let lh = row(&rows, Case::LakeBumpyWalls, "lee_han", 0.1);
    assert!(d.linf < 1e-8 && d.front < 1e-8, "{} {}", d.linf, d.front);
    assert!(lh.linf > 1e-3, "{}", lh.linf);

    // The cylindrical dam break: round before the wall to 2 % (issue 4's bound; measured
    // 0.99 % at Δx = 0.02 m), and closer to axisymmetric after the reflection than the
    // difference form (L1 1.7e-3 against 1.7e-2).
    let d = row(&rows, Case::Cylindrical, "default", 0.02);
    let diff = row(&rows, Case::Cylindrical, "difference", 0.02);
    assert!(d.front < 0.02, "{}", d.front);
    assert!(d.l1 < diff.l1, "{} {}", d.l1, diff.l1);

    // The outputs: CSV with a line a run, the report, and the plots at their sizes.
    let dir = std::env::temp_dir().join(format!("shallows-validate-{}", std::process::id()));
    let written = validate::write_all(&rows, true, &dir).unwrap();
    let csv = std::fs::read_to_string(dir.join("validation.csv")).unwrap();
    assert_eq!(csv.lines().count(), rows.len() + 1);
    let md = std::fs::read_to_string(dir.join("validation.md")).unwrap();
    assert!(md.contains("## Goals") && md.contains("| lake_hump"));
    for (name, size) in [
        ("convergence.png", (1600, 900)),
        ("convergence_particles.png", (1600, 900)),
        ("pareto.png", (1600, 900)),
        ("profile_stoker.png", (1000, 600)),
    ] {
        let img = image::open(dir.join(name)).unwrap();
        assert_eq!((img.width(), img.height()), size, "{name}");
    }
    assert!(written.iter().all(|p| p.exists()));
    let _ = std::fs::remove_dir_all(&dir);
}
