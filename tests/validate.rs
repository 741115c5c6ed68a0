//! The validation suite's quick subset (`shallows validate --quick`, issue 6): every case in
//! the default mode, Lee & Han and the default with bore viscosity, at the cheap
//! resolutions, each error asserted against its analytic reference with the bound it meets
//! here and the reason for that bound.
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

    // Ritter (analytic fan): the mean error falls with Δx. Measured 1.67 % → 1.02 % (default)
    // and 0.93 % → 0.51 % (Lee & Han) from Δx = 0.05 to 0.025 m; an order of at least 0.5 is
    // asserted (measured 0.71 and 0.87), and the error within 2 % at 0.05 m.
    for mode in ["default", "lee_han"] {
        let (a, b) = (
            row(&rows, Case::Ritter1d, mode, 0.05),
            row(&rows, Case::Ritter1d, mode, 0.025),
        );
        assert!(a.l1 < 0.02, "{mode} {}", a.l1);
        assert!((a.l1 / b.l1).log2() > 0.5, "{mode} {} {}", a.l1, b.l1);
    }
    // The 1 %-depth front: Lee & Han's within one support (2.6 Δx) of Ritter's. The
    // difference form's lags, because its thin edge has to drain before it feels a slope
    // (−0.35 m at Δx = 0.05 m, −0.20 m at 0.025 m): the lag must shrink with Δx.
    let lh = row(&rows, Case::Ritter1d, "lee_han", 0.025);
    assert!(lh.front.abs() < 2.6 * 0.025, "{}", lh.front);
    let (a, b) = (
        row(&rows, Case::Ritter1d, "default", 0.05),
        row(&rows, Case::Ritter1d, "default", 0.025),
    );
    assert!(
        b.front.abs() < 0.7 * a.front.abs(),
        "{} {}",
        a.front,
        b.front
    );

    // Stoker (analytic middle state and bore): the bore viscosity halves the default mode's
    // error, the post-bore oscillations it removes (measured 1.53 % → 0.62 % at Δx = 5 m;
    // Lee & Han alone 0.76 %), and the bore sits within 2 supports of Stoker's.
    let plain = row(&rows, Case::Stoker, "default", 5.0);
    let bore = row(&rows, Case::Stoker, "default_bore", 5.0);
    assert!(bore.l1 < 0.5 * plain.l1, "{} {}", bore.l1, plain.l1);
    assert!(bore.l1 < 0.008, "{}", bore.l1);
    assert!(bore.front.abs() < 2.0 * 2.6 * 5.0, "{}", bore.front);

    // Thacker (analytic rigid oscillation): the corrected difference form is exact for the
    // planar surface, so after one period the default mode's centroid is within the goal of
    // 2 % of ζ by far (measured 1.9e-4) and its velocity in phase (1.9e-4 rad); Lee & Han,
    // whose bed term and E4 are not exact for it, is worse (depth error 3.7e-3 vs 7.9e-5).
    let d = row(&rows, Case::Thacker, "default", 150.0);
    let lh = row(&rows, Case::Thacker, "lee_han", 150.0);
    assert!(
        d.centroid < 0.02 && d.phase < 0.02,
        "{} {}",
        d.centroid,
        d.phase
    );
    assert!(d.l1 < 1e-3 && lh.l1 > 10.0 * d.l1, "{} {}", d.l1, lh.l1);

    // Lake at rest over the hump (η₀ exact): within the goal 1e-4 η₀ (measured 3.0e-6 at
    // Δx = 0.1 m); Lee & Han is not well balanced (1.5e-2).
    let d = row(&rows, Case::LakeHump, "default", 0.1);
    let lh = row(&rows, Case::LakeHump, "lee_han", 0.1);
    assert!(d.linf < 1e-4, "{}", d.linf);
    assert!(lh.linf > 100.0 * d.linf, "{} {}", lh.linf, d.linf);

    // Inside walls over bumps, for 5 s: the default mode stays within 1e-2 η₀ (measured
    // 4.3e-3; the goal 1e-4 is not met, README "Validation"); Lee & Han does not hold it
    // (3.3 η₀).
    let d = row(&rows, Case::LakeBumpyWalls, "default", 0.1);
    let lh = row(&rows, Case::LakeBumpyWalls, "lee_han", 0.1);
    assert!(d.linf < 1e-2, "{}", d.linf);
    assert!(lh.linf > 10.0 * d.linf, "{} {}", lh.linf, d.linf);

    // The cylindrical dam break: round before the wall to 2 % (issue 4's bound; measured
    // 0.92 % at Δx = 0.02 m).
    let d = row(&rows, Case::Cylindrical, "default", 0.02);
    assert!(d.front < 0.02, "{}", d.front);

    // The outputs: CSV with a line a run, the report, and the plots at their sizes.
    let dir = std::env::temp_dir().join(format!("shallows-validate-{}", std::process::id()));
    let written = validate::write_all(&rows, true, &dir).unwrap();
    let csv = std::fs::read_to_string(dir.join("validation.csv")).unwrap();
    assert_eq!(csv.lines().count(), rows.len() + 1);
    let md = std::fs::read_to_string(dir.join("validation.md")).unwrap();
    assert!(md.contains("## Goals") && md.contains("| lake_hump"));
    for (name, size) in [
        ("convergence.png", (1600, 900)),
        ("pareto.png", (1600, 900)),
        ("profile_stoker.png", (1000, 600)),
    ] {
        let img = image::open(dir.join(name)).unwrap();
        assert_eq!((img.width(), img.height()), size, "{name}");
    }
    assert!(written.iter().all(|p| p.exists()));
    let _ = std::fs::remove_dir_all(&dir);
}
