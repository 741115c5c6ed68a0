//! Open boundaries and friction (issue 8): inlets, outlets, point sources and the DEM's edge
//! keep the volume balance exact, and Manning friction gives its normal depth.
use crate::common::*;
use shallows::Simulation;
use shallows::world::heightmap::Heightmap;
use shallows::world::terrain::Terrain;

fn run(text: &str, t: f64) -> Simulation {
    let mut sim = Simulation::from_scene(&scene(text)).expect("builds");
    sim.advance_to(t).expect("runs");
    sim
}

/// V_end = V_start + V_in − V_out − V_off, to rounding.
fn assert_balanced(sim: &Simulation, name: &str) {
    let v = sim.particles().total_volume();
    let e = sim.volume_expected();
    let scale = sim.volume_start() + sim.openings().volume_in;
    println!(
        "{name}: volume balance off by {:.1e}",
        ((v - e) / scale).abs()
    );
    assert!(
        ((v - e) / scale).abs() < 1e-12,
        "{name}: volume {v} but the balance says {e}"
    );
}

/// A supercritical channel (slope 0.04, n = 0.03, Q = 0.2 m³/s over 1 m) fed at its normal
/// depth: Manning's formula h = (Q n / (W √S))^{3/5} = 0.1220 m, u = 1.640 m/s. The walls are
/// frictionless, so the wide-channel form (hydraulic radius h) is exact for the model. An
/// outlet at x = 29 m removes what arrives.
#[test]
fn a_channel_with_manning_friction_runs_at_its_normal_depth() {
    let text = r#"
[terrain]
kind = "plane"
slope = [-0.04, 0.0]
[model]
dx = 0.1
manning = 0.03
[time]
end = 20.0
[[wall]]
chain = [[0, 0], [30, 0]]
[[wall]]
chain = [[30, 1], [0, 1]]
[[inflow]]
chain = [[0, 1], [0, 0]]
depth = 0.122
discharge = 0.2
[[outflow]]
chain = [[29, -0.5], [29, 1.5]]
"#;
    let sim = run(text, 20.0);
    assert_balanced(&sim, "channel");
    let (n, s, q) = (0.03f64, 0.04f64, 0.2f64);
    let h_n = (q * n / s.sqrt()).powf(0.6);
    let u_n = q / h_n;
    let p = sim.particles();
    let mid: Vec<usize> = (0..p.len())
        .filter(|&i| (4.0..14.0).contains(&p.x[i]) && (0.3..0.7).contains(&p.y[i]))
        .collect();
    let mean = |f: &dyn Fn(usize) -> f64| mid.iter().map(|&i| f(i)).sum::<f64>() / mid.len() as f64;
    let (h, u) = (mean(&|i| p.h[i]), mean(&|i| p.u[i]));
    println!(
        "normal depth {h_n:.4} m, SPH {h:.4} m ({:+.2} %); velocity {u_n:.4}, SPH {u:.4} ({:+.2} %); out {:.3} m³",
        100.0 * (h / h_n - 1.0),
        100.0 * (u / u_n - 1.0),
        sim.openings().volume_out
    );
    assert!((h / h_n - 1.0).abs() < 0.03, "depth {h} against {h_n}");
    assert!((u / u_n - 1.0).abs() < 0.02, "velocity {u} against {u_n}");
    assert!(sim.openings().particles_out > 100);
    // Nothing got out anywhere but the outlet: all inside the channel.
    assert!((0..p.len()).all(|i| p.x[i] > 0.0 && p.x[i] < 29.2 && p.y[i] > 0.0 && p.y[i] < 1.0));
}

/// An inlet filling a closed channel: it releases Q t to within one row, and every particle
/// stays in front of it.
#[test]
fn an_inlet_releases_its_hydrograph_and_nothing_escapes_behind_it() {
    let text = r#"
[terrain]
kind = "flat"
[model]
dx = 0.05
[time]
end = 1.0
[[wall]]
chain = [[0, 0], [4, 0], [4, 1], [0, 1]]
[[inflow]]
chain = [[0, 1], [0, 0]]
depth = 0.3
discharge = [[0.0, 0.0], [0.5, 0.4], [1.0, 0.4]]
"#;
    let sim = run(text, 1.0);
    assert_balanced(&sim, "inlet");
    // ∫Q dt = 0.5 · 0.5 · 0.4 + 0.5 · 0.4 = 0.3 m³; one row is 0.3 m · 1 m · 0.0465 m.
    let row = 0.3 * 1.0 * 0.05 * (2.0 / 3f64.sqrt()).sqrt() * 0.5 * 3f64.sqrt();
    let vin = sim.openings().volume_in;
    assert!((vin - 0.3).abs() <= row + 1e-12, "released {vin} m³");
    let p = sim.particles();
    assert!(
        (0..p.len()).all(|i| p.x[i] > 0.0),
        "a particle went behind the inlet"
    );
}

/// A dam break over a small DEM runs off its edge: the particles that leave are removed and
/// counted, and none is left outside the grid.
#[test]
fn particles_leaving_the_terrain_are_removed_and_counted() {
    let z: Vec<f64> = (0..20 * 10).map(|k| -0.01 * (k % 20) as f64).collect();
    let terrain = Terrain::Grid(Heightmap::new(20, 10, [0.0, 0.0], 0.1, z));
    let s = scene(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.04\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.2, 0.2], max = [1.0, 0.8] }\ndepth = 0.3\n",
    );
    let mut sim = Simulation::from_scene_over(&s, terrain).unwrap();
    sim.advance_to(1.5).unwrap();
    assert_balanced(&sim, "off the terrain");
    let o = sim.openings();
    assert!(
        o.particles_off_terrain > 50 && o.volume_off_terrain > 0.0,
        "{o:?}"
    );
    let p = sim.particles();
    assert!((0..p.len()).all(|i| (0.0..=2.0).contains(&p.x[i]) && (0.0..=1.0).contains(&p.y[i])));
}

/// A point source on a flat bed releases Q t as particles of d Δx², spread round its point.
#[test]
fn a_point_source_releases_its_discharge() {
    let text = "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.05\n[time]\nend = 1.0\n[[source]]\nat = [1.0, 1.0]\ndischarge = 0.01\ndepth = 0.2\n";
    let sim = run(text, 2.0);
    assert_balanced(&sim, "source");
    let each = 0.2 * 0.05 * 0.05;
    let vin = sim.openings().volume_in;
    assert!((vin - 0.02).abs() <= each + 1e-12, "released {vin} m³");
    assert_eq!(sim.particles().len(), (vin / each).round() as usize);
    assert!(sim.particles().h.iter().all(|h| h.is_finite() && *h > 0.0));
}

/// A source on a dry bed does work on the water it releases into; the budget books it at each
/// release, so the energy changes of the release steps sum to what it counted, at any step
/// length, and the steps between lose energy (α's dissipation). Measured over 2 s: the jumps
/// 1.58e-2 / 1.55e-2 / 1.55e-2 against 1.60e-2 / 1.62e-2 / 1.65e-2 counted at cfl 0.25 / 0.1
/// / 0.02 (within 7 %; asserted at 0.25 and 0.02 within 10 %). Dropping each particle 0.3 Δx from the last, as sources once did,
/// piled the water up: the jumps 9e-3 against 8.6e-3 … 1.4e-2 counted, and at cfl 0.25 the
/// run stopped itself for energy growth.
#[test]
fn a_source_books_the_work_of_its_releases() {
    for cfl in [0.25, 0.02] {
        let text = format!(
            "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.05\ncfl = {cfl}\n[time]\nend = 2.0\n[[source]]\nat = [1.0, 1.0]\ndischarge = 0.01\ndepth = 0.2\n"
        );
        let mut sim = Simulation::from_scene(&scene(&text)).expect("builds");
        let (mut jumps, mut counted, mut between) = (0.0, 0.0, 0.0);
        while sim.time() < 2.0 {
            let (n, e, inflow) = (
                sim.particles().len(),
                sim.energy().total(),
                sim.energy_budget().inflow,
            );
            sim.step(2.0).expect("steps");
            let de = sim.energy().total() - e;
            if sim.particles().len() > n {
                jumps += de;
                counted += sim.energy_budget().inflow - inflow;
            } else {
                between += de;
            }
        }
        println!(
            "cfl {cfl}: release jumps {jumps:.4e}, counted {counted:.4e}, between {between:.4e}"
        );
        assert!(
            (jumps - counted).abs() < 0.1 * counted,
            "cfl {cfl}: {jumps} against {counted}"
        );
        assert!(
            between < 0.0,
            "cfl {cfl}: the steps between releases gained {between}"
        );
    }
}

/// Cost follows the water: a 30 m pond in a bowl on a 100 km × 100 km DEM (10⁶ cells of 100 m)
/// holds no more memory, apart from the heightmap itself, than the same pond on a 2 km DEM.
#[test]
fn a_pond_on_a_huge_terrain_costs_what_it_costs_on_a_small_one() {
    let pond = |cells: usize| {
        let cell = 100.0;
        let half = 0.5 * cells as f64 * cell;
        let z: Vec<f64> = (0..cells * cells)
            .map(|k| {
                let (x, y) = (
                    ((k % cells) as f64 + 0.5) * cell - half,
                    ((k / cells) as f64 + 0.5) * cell - half,
                );
                1e-6 * (x * x + y * y)
            })
            .collect();
        let terrain = Terrain::Grid(Heightmap::new(cells, cells, [-half, -half], cell, z));
        let s = scene(
            "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.5\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [-15.0, -15.0], max = [15.0, 15.0] }\ndepth = 0.5\n",
        );
        let mut sim = Simulation::from_scene_over(&s, terrain).unwrap();
        sim.advance_to(1.0).unwrap();
        (sim.memory(), sim.particles().len(), sim.steps())
    };
    let (big, n_big, steps_big) = pond(1000);
    let (small, n_small, steps_small) = pond(20);
    println!(
        "100 km DEM: {} B for {n_big} particles + {} B of heightmap; 2 km DEM: {} B + {} B",
        big.per_particle_parts(),
        big.terrain,
        small.per_particle_parts(),
        small.terrain
    );
    assert_eq!((n_big, steps_big), (n_small, steps_small));
    assert_eq!(big.terrain, 8 * 1_000_000);
    assert!(
        big.per_particle_parts() <= small.per_particle_parts() + small.per_particle_parts() / 100,
        "{big:?} against {small:?}"
    );
}

/// A periodic channel over a heightmap whose extent stops short of the period: the wrap keeps
/// every particle, so none is "off the terrain" (the validation lakes are built this way).
#[test]
fn a_periodic_axis_has_no_edge_to_leave_by() {
    let z: Vec<f64> = (0..40 * 3)
        .map(|k| 0.01 * ((k % 40) as f64 * 0.3).sin())
        .collect();
    let terrain = Terrain::Grid(Heightmap::new(40, 3, [-0.025, -0.075], 0.05, z));
    let s = scene(
        "[terrain]\nkind = \"flat\"\n[model]\ndimensions = 1\ndx = 0.05\nperiodic_x = [0.0, 2.0]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [2.0, 1.0] }\nlevel = 0.5\nvelocity = [0.5, 0.0]\n",
    );
    let mut sim = Simulation::from_scene_over(&s, terrain).unwrap();
    let n = sim.particles().len();
    sim.advance_to(1.0).unwrap();
    assert_eq!(sim.particles().len(), n);
    assert_eq!(sim.openings().particles_off_terrain, 0);
    assert_balanced(&sim, "periodic");
}

/// Wall views are kept only near walls: a round lake of radius 10 m inside a circular wall
/// holds, per particle, the wall-free amount plus the pre-drift positions (16 B), the view
/// slot (4 B), and a view with its segments, its Γ and its owner index for the particles the near mask cannot
/// rule out. The mask's cells are 4/3 of its reach (the support plus the visibility's fade,
/// 0.31 m) and a marked cell may lie up to 3 cells from the wall, so at most the ring
/// r > 10.3 − 4 · 0.31 m gets a view. A mask that answered for a smaller radius than the
/// views ask would give every particle one.
#[test]
fn wall_views_cost_memory_only_near_walls() {
    let lake = |walled: bool| {
        let wall = if walled {
            "[[wall]]\nloop = [".to_string()
                + &(0..256)
                    .map(|k| {
                        let a = std::f64::consts::TAU * k as f64 / 256.0;
                        format!("[{}, {}]", 10.3 * a.cos(), 10.3 * a.sin())
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
                + "]\n"
        } else {
            String::new()
        };
        let poly = (0..128)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 128.0;
                format!("[{}, {}]", 10.0 * a.cos(), 10.0 * a.sin())
            })
            .collect::<Vec<_>>()
            .join(", ");
        let text = format!(
            "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.1\nsmoothing = {{ kind = \"fixed\" }}\n[time]\nend = 1.0\n{wall}[[fluid]]\npolygon = [{poly}]\ndepth = 0.5\n"
        );
        let mut sim = Simulation::from_scene(&scene(&text)).unwrap();
        sim.step(f64::INFINITY).unwrap();
        let n = sim.particles().len();
        (sim.memory().per_particle_parts() as f64 / n as f64, n)
    };
    let (open, n) = lake(false);
    let (walled, _) = lake(true);
    // A view holds 32 B and 40 B a segment it keeps: the 256-gon's sides are 0.25 m, so a
    // disc of the support and the fade past it (0.31 m) meets at most four of them.
    let view = (32 + 4 * 40 + std::mem::size_of::<shallows::step::wall_mass::Gamma>() + 4) as f64;
    println!(
        "{n} particles: {open:.0} B/particle without walls, {walled:.0} with ({view} B a view)"
    );
    let near = 1.0 - ((10.3 - 4.0 * 0.31) / 10.0f64).powi(2);
    assert!(
        walled - open < 20.0 + view * near,
        "{walled} against {open}: {:.0} % of the particles hold a view, at most {:.0} % may",
        100.0 * (walled - open - 20.0) / view,
        100.0 * near
    );
}

/// An inlet drawn the wrong way round would release its water behind itself, off the DEM:
/// the scene is refused and told to reverse the chain.
#[test]
fn an_inlet_facing_out_of_the_domain_is_refused() {
    let z = vec![0.0; 20 * 10];
    let terrain = Terrain::Grid(Heightmap::new(20, 10, [0.0, 0.0], 0.1, z));
    let text = "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.04\n[time]\nend = 1.0\n[[inflow]]\nchain = [[0.0, 0.2], [0.0, 0.8]]\ndepth = 0.2\nvelocity = 0.5\n";
    let e = Simulation::from_scene_over(&scene(text), terrain.clone())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("[[inflow]] number 1, segment 1") && e.contains("reverse"),
        "{e}"
    );
    let fixed = text.replace("[[0.0, 0.2], [0.0, 0.8]]", "[[0.0, 0.8], [0.0, 0.2]]");
    assert!(Simulation::from_scene_over(&scene(&fixed), terrain).is_ok());
}
