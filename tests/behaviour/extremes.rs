//! The extremes corpus (issue 7): each case runs to its end with every particle finite, no
//! panic and the volume exact (Σ V_i is constant by construction, so it may differ only by
//! the summation's rounding), and where the physics leaves the model, the run says so.
use crate::common::*;
use shallows::Simulation;

/// Every particle's position, velocity, height and support finite, heights positive, and
/// the total volume equal to the start's to rounding.
fn assert_sane(sim: &Simulation, name: &str) {
    let p = sim.particles();
    for i in 0..p.len() {
        let row = [
            p.x[i], p.y[i], p.u[i], p.v[i], p.h[i], p.l[i], p.ax[i], p.ay[i],
        ];
        assert!(
            row.iter().all(|v| v.is_finite()) && p.h[i] > 0.0,
            "{name}: particle {} is {row:?}",
            p.id[i]
        );
    }
    let v0 = sim.volume_start();
    let v1 = p.total_volume();
    assert!(
        ((v1 - v0) / v0).abs() <= 1e-14,
        "{name}: volume {v0} → {v1}"
    );
}

fn run(text: &str, t: f64) -> Simulation {
    let mut sim = Simulation::from_scene(&scene(text)).expect("builds");
    sim.advance_to(t).expect("runs");
    sim
}

/// A 1 m dam breaking onto a film of depth `film` (m): the depth ratio 1/film, and a front
/// whose leading particles are `film` deep.
fn onto_film(film: f64) -> String {
    format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.02\nperiodic_y = [0.0, 0.2]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = {{ min = [0.0, 0.0], max = [1.0, 0.2] }}\ndepth = 1.0\n[[fluid]]\nrectangle = {{ min = [1.0, 0.0], max = [4.0, 0.2] }}\ndepth = {film}\n"
    )
}

#[test]
fn depth_ratios_up_to_1e9_stay_finite_and_the_film_stays_positive() {
    for film in [1e-6, 1e-9] {
        let sim = run(&onto_film(film), 0.3);
        assert_sane(&sim, &format!("film {film}"));
        // Ritter's front is at 1 + 2 √g · 0.3 = 2.88 m; beyond the largest support (0.21 m)
        // the film has not felt it, and its own waves are as slow as √(g · film).
        let p = sim.particles();
        let ahead: Vec<usize> = (0..p.len())
            .filter(|&i| (3.2..3.8).contains(&p.x[i]))
            .collect();
        assert!(!ahead.is_empty());
        let speed = ahead
            .iter()
            .map(|&i| p.u[i].hypot(p.v[i]))
            .fold(0.0, f64::max);
        let depth = ahead
            .iter()
            .map(|&i| (p.h[i] / film - 1.0).abs())
            .fold(0.0, f64::max);
        println!(
            "film {film}: {} particles ahead, max speed {speed:.3e}, depth off by {depth:.1e}",
            ahead.len()
        );
        assert!(speed < (G * film).sqrt(), "film {film}: {speed} m/s");
        assert!(depth < 1e-2, "film {film}: depth off by {depth}");
    }
}

/// A dam break with the numerical viscosity off (α = 0, μ = 0), and one at CFL 1.
#[test]
fn zero_viscosity_and_cfl_one_stay_finite() {
    let base = onto_film(0.1);
    for (name, extra) in [
        ("zero viscosity", "artificial_viscosity = 0.0\n"),
        ("cfl 1", "cfl = 1.0\n"),
    ] {
        let text = base.replace("[model]\n", &format!("[model]\n{extra}"));
        let sim = run(&text, 1.0);
        assert_sane(&sim, name);
    }
}

/// A fixed [time] dt above the stability limit is clamped to the limit and counted; one
/// below it is taken as given.
#[test]
fn a_fixed_step_above_the_limit_is_clamped_and_counted() {
    let text = onto_film(0.1).replace("[time]\n", "[time]\ndt = 1.0\n");
    let sim = run(&text, 0.2);
    assert_sane(&sim, "dt = 1 s");
    assert_eq!(
        sim.clamped_steps(),
        sim.steps(),
        "every step was above the limit"
    );
    let small = onto_film(0.1).replace("[time]\n", "[time]\ndt = 1e-4\n");
    let sim = run(&small, 0.02);
    assert_eq!(sim.clamped_steps(), 0);
    let d = sim.dt_stats().unwrap();
    // 200 steps of exactly 1e-4 s, and at most one split of the last (rounding in the sum).
    assert!(
        d.max == 1e-4 && (200..=201).contains(&sim.steps()),
        "{d:?}, {} steps",
        sim.steps()
    );
    // And it is an input error when not positive.
    let bad = onto_film(0.1).replace("[time]\n", "[time]\ndt = -1.0\n");
    let e = shallows::Scene::parse(&bad, std::path::Path::new("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("s.toml") && e.contains("dt") && e.contains("fix"),
        "{e}"
    );
    // And when it is so small the run would never end.
    let tiny = onto_film(0.1).replace("[time]\n", "[time]\ndt = 1e-20\n");
    let e = shallows::Scene::parse(&tiny, std::path::Path::new("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("10⁹ steps"), "{e}");
}

/// g = 0: no pressure and no slope force, so uniform motion is exact: every particle moves
/// by u t, and the heights do not change.
#[test]
fn without_gravity_a_uniform_flow_translates_exactly() {
    let text = "[terrain]\nkind = \"plane\"\nslope = [0.1, 0.0]\n[model]\ng = 0.0\ndx = 0.05\nviscosity = 0.001\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [1.0, 1.0] }\ndepth = 0.5\nvelocity = [1.0, 0.5]\n";
    let start = Simulation::from_scene(&scene(text)).unwrap();
    let sim = run(text, 1.0);
    assert_sane(&sim, "g = 0");
    let (a, b) = (start.particles(), sim.particles());
    let by_id = |p: &shallows::world::particles::Particles| {
        let mut v: Vec<[f64; 3]> = (0..p.len()).map(|i| [p.x[i], p.y[i], p.h[i]]).collect();
        let mut order: Vec<usize> = (0..p.len()).collect();
        order.sort_by_key(|&i| p.id[i]);
        v = order.iter().map(|&i| v[i]).collect();
        v
    };
    let worst = by_id(a)
        .iter()
        .zip(by_id(b))
        .map(|(s, e)| {
            let d = (e[0] - s[0] - 1.0).abs().max((e[1] - s[1] - 0.5).abs());
            d.max((e[2] - s[2]).abs())
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-12, "off uniform translation by {worst:.2e}");
}

/// Two bodies filling the same rectangle put two particles on every site. The force walk
/// takes each pair once, for both particles, so the twins' sums run in different orders and
/// differ in their last bits; the short-range repulsion, which pushes at its full strength at
/// any r > 0, then parts them, and the energy it held (largest at r = 0) goes into the flow.
/// What must hold: nothing breaks (finite states, volume exact), the twins part, and the
/// flow stays that of one body of twice the depth to within its particle scale: the front
/// within 0.1 Δx of that body's (measured: 0.038 Δx). (With a fixed support: an adaptive
/// one, l ∝ √(V/h), would give the half-volume twins a smaller one.)
#[test]
fn coincident_particles_part_and_flow_as_one_body_of_twice_the_volume() {
    let one = |depth: f64| {
        format!(
            "[[fluid]]\nrectangle = {{ min = [0.0, 0.0], max = [1.0, 0.5] }}\ndepth = {depth}\n"
        )
    };
    let dx = 0.025;
    let head = "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.025\nsmoothing = { kind = \"fixed\" }\nperiodic_y = [0.0, 0.5]\n[time]\nend = 1.0\n";
    let twin = run(&format!("{head}{}{}", one(0.5), one(0.5)), 0.2);
    let single = run(&format!("{head}{}", one(1.0)), 0.2);
    assert_sane(&twin, "coincident");
    let front = |sim: &Simulation| sim.particles().x.iter().cloned().fold(f64::MIN, f64::max);
    let (a, b) = (front(&twin), front(&single));
    let p = twin.particles();
    let mut sites: Vec<[u64; 2]> = (0..p.len())
        .map(|i| [p.x[i].to_bits(), p.y[i].to_bits()])
        .collect();
    sites.sort();
    sites.dedup();
    println!(
        "front: twins {a:.9}, single body {b:.9} ({:.3} Δx); {} sites for {} particles",
        (a - b).abs() / dx,
        sites.len(),
        p.len()
    );
    assert_eq!(p.len(), 2 * single.particles().len());
    assert!(sites.len() > p.len() / 2, "the twins did not part");
    assert!(
        (a - b).abs() < 0.1 * dx,
        "twins' front {a}, single body's {b}"
    );
}

/// One particle alone: its neighbourhood is itself, so by symmetry it feels no force. The
/// adaptive support's h = d (l₀/l)² (d its reference depth, the depth it was made at) has no
/// fixed point for it, so l grows to its bound 4 l₀, where it is held: the height floors at
/// its own sum there, V W(0, 4 l₀).
#[test]
fn an_isolated_particle_stays_put_at_its_floor_height() {
    let text = "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.1\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [0.05, 0.05] }\ndepth = 0.5\n";
    let sim = run(text, 1.0);
    assert_sane(&sim, "isolated");
    let p = sim.particles();
    assert_eq!(p.len(), 1);
    assert_eq!((p.u[0], p.v[0]), (0.0, 0.0));
    let l0 = sim.model().kernel.support();
    let floor = p.vol[0] * sim.model().kernel.with_support(4.0 * l0).w(0.0);
    assert_eq!(p.l[0], 4.0 * l0);
    assert!(
        (p.h[0] / floor - 1.0).abs() < 1e-12,
        "h {} vs floor {floor}",
        p.h[0]
    );
}

/// UTM-sized coordinates: the same dam break 4.8e5 m east and 7.7e6 m north. A float near
/// 7.7e6 resolves only 9e-10 m; in absolute coordinates that rounding grew to 2.5e-6 m in
/// depth by 0.2 s. The simulation works relative to a local origin instead, so the far run
/// is bitwise the run at the origin, and its outputs are in the scene's coordinates.
#[test]
fn utm_sized_coordinates_work_relative_to_a_local_origin() {
    let at = |x0: f64, y0: f64| {
        format!(
            "[terrain]\nkind = \"plane\"\nz0 = {}\nslope = [0.0625, 0.0]\n[model]\ndx = 0.02\nperiodic_y = [{y0}, {}]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = {{ min = [{x0}, {y0}], max = [{}, {}] }}\ndepth = 1.0\n",
            -0.0625 * x0,
            y0 + 0.25,
            x0 + 1.0,
            y0 + 0.25
        )
    };
    // Offsets and sizes exactly representable, so both scenes describe the same numbers.
    let (x0, y0) = (4.8e5, 7.7e6);
    let far = run(&at(x0, y0), 0.2);
    let near = run(&at(0.0, 0.0), 0.2);
    assert_sane(&far, "UTM");
    assert_eq!(far.origin(), [x0, y0]);
    assert_eq!(near.origin(), [0.0, 0.0]);
    let bits = |s: &Simulation| {
        let p = s.particles();
        (0..p.len())
            .map(|i| [p.x[i], p.y[i], p.u[i], p.h[i]].map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert!(
        bits(&far) == bits(&near),
        "the far run differs from the run at the origin"
    );
    // The CSV reports scene coordinates.
    let csv = String::from_utf8(shallows::output::particles_csv(&far).unwrap()).unwrap();
    let first: Vec<f64> = csv
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        (first[0] - x0).abs() < 10.0 && (first[1] - y0).abs() < 1.0,
        "{first:?}"
    );
}

/// 10⁶ particles: a periodic lake at rest, fixed support, three steps. Everything stays
/// finite and the lake stays at rest (a lattice in equilibrium under the difference form).
#[test]
fn a_million_particles_step_finitely() {
    let text = "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.01\nsmoothing = { kind = \"fixed\" }\nperiodic_x = [0.0, 10.01]\nperiodic_y = [0.0, 10.01]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [10.01, 10.01] }\ndepth = 0.5\n";
    let mut sim = Simulation::from_scene(&scene(text)).unwrap();
    assert!(
        sim.particles().len() >= 1_000_000,
        "{}",
        sim.particles().len()
    );
    for _ in 0..3 {
        sim.step(f64::INFINITY).unwrap();
    }
    assert_sane(&sim, "10⁶");
    let p = sim.particles();
    let speed = (0..p.len())
        .map(|i| p.u[i].hypot(p.v[i]))
        .fold(0.0, f64::max);
    assert!(
        speed < 1e-9 * (G * 0.5).sqrt(),
        "a lake at rest moved at {speed:.2e} m/s"
    );
}

/// Water released on a 56° bed: outside the shallow water model; it runs finitely, and the
/// simulation reports the slope so the CLI can warn.
#[test]
fn a_bed_steeper_than_45_degrees_is_reported() {
    let text = "[terrain]\nkind = \"plane\"\nslope = [1.5, 0.0]\n[model]\ndx = 0.05\nperiodic_y = [0.0, 0.5]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [1.0, 0.5] }\ndepth = 0.3\n";
    let sim = run(text, 0.3);
    assert_sane(&sim, "56°");
    assert!((sim.steepest_wet_slope() - 1.5).abs() < 1e-9);
    assert!(sim.steepest_wet_slope() > shallows::sim::STEEPEST_VALID_SLOPE);
}

/// A wall of zero thickness (a chain, 40 m long) in the open: a dam break hits it at
/// Ritter's speed, and no particle gets through.
#[test]
fn a_wall_thinner_than_the_spacing_holds_a_dam_break() {
    let text = "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.02\n[time]\nend = 1.0\n[[wall]]\nchain = [[1.5, -20.0], [1.5, 20.0]]\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [1.0, 0.6] }\ndepth = 1.0\n";
    let mut sim = Simulation::from_scene(&scene(text)).unwrap();
    let mut hit = 0.0f64;
    while sim.time() < 1.0 {
        sim.step(1.0).unwrap();
        let p = sim.particles();
        let beyond = (0..p.len()).filter(|&i| p.x[i] >= 1.5).count();
        assert_eq!(
            beyond,
            0,
            "{beyond} particles crossed the thin wall at t = {}",
            sim.time()
        );
        let fastest = (0..p.len())
            .filter(|&i| p.x[i] > 1.4)
            .map(|i| p.u[i])
            .fold(0.0, f64::max);
        hit = hit.max(fastest);
    }
    assert_sane(&sim, "thin wall");
    // The front reaches the wall at Ritter's speed (2 √(g h0) = 6.3 m/s, less at 1 % depth).
    assert!(hit > 2.0, "the flow never hit the wall ({hit} m/s)");
}

/// An empty scene (no [[fluid]]) is an input error that says what to add.
#[test]
fn an_empty_scene_is_an_input_error() {
    let e = shallows::Scene::parse(
        "[terrain]\nkind = \"flat\"\n[time]\nend = 1.0\n",
        std::path::Path::new("empty.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("empty.toml") && e.contains("[[fluid]]") && e.contains("fix"),
        "{e}"
    );
}

/// A runaway: water on a frictionless 56° bed accelerates at g |∇b| = 14.7 m/s² without
/// bound, and passes the blow-up threshold (100 √(g · 1 m) = 313 m/s) near t = 21 s. The run
/// stops; `summary.json` names the time, the particle and the cause (the steep bed), and
/// every frame written before is whole.
#[test]
fn a_runaway_stops_the_run_and_keeps_what_was_written() {
    let text = "[terrain]\nkind = \"plane\"\nslope = [-1.5, 0.0]\n[model]\ndimensions = 1\ndx = 1.0\n[time]\nend = 60.0\nframes = 30\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [40.0, 1.0] }\ndepth = 0.3\n[output]\npng = false\n";
    let s = scene(text);
    let out = std::env::temp_dir().join(format!("shallows-blowup-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let err = shallows::run::run(&s, &out, &mut ()).unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(err, shallows::Error::Numerical(_)), "{msg}");
    assert!(
        msg.contains("blow-up") && msg.contains("at particle") && msg.contains("t = "),
        "{msg}"
    );
    assert!(
        msg.contains("likely cause: the bed there is as steep as 1.50"),
        "{msg}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let status = summary["status"].as_str().unwrap();
    assert!(
        status.starts_with("failed:") && status.contains("steep"),
        "{status}"
    );
    // 313 m/s at 14.7 m/s² is reached at 21.3 s, plus the initial wave speed's share.
    let t_stop = summary["time"].as_f64().unwrap();
    assert!((18.0..24.0).contains(&t_stop), "stopped at {t_stop} s");
    let files: Vec<String> = summary["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .filter(|f| f.starts_with("particles_"))
        .collect();
    assert_eq!(
        files.len(),
        (t_stop / 2.0).floor() as usize + 1,
        "{files:?}"
    );
    // energy.csv holds a row per frame written.
    let energy = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    assert_eq!(energy.lines().count(), files.len() + 1);
    for f in &files {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(text.lines().count() > 30, "{f} is short");
        for line in text.lines().skip(1) {
            assert!(
                line.split(',')
                    .all(|v| v.parse::<f64>().is_ok_and(f64::is_finite)),
                "{f}: {line}"
            );
        }
    }
    let stray: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "part"))
        .collect();
    assert!(stray.is_empty(), "{stray:?}");
    let _ = std::fs::remove_dir_all(&out);
}

/// A velocity absurd for the scene (10¹² m/s) collapses the stable step to 10⁻¹⁴ s: the run
/// would never end. It stops at once with a diagnostic instead.
#[test]
fn a_collapsed_step_is_reported_as_a_stall() {
    let text = onto_film(0.1).replace("depth = 1.0\n", "depth = 1.0\nvelocity = [1e12, 0.0]\n");
    let mut sim = Simulation::from_scene(&scene(&text)).unwrap();
    let e = sim.advance_to(1.0).unwrap_err().to_string();
    assert!(
        e.contains("stalled") && e.contains("velocity") && e.contains("10⁹ steps"),
        "{e}"
    );
    assert_eq!(sim.steps(), 0);
}
