//! GIS geometry as it comes (issue 15): loops that share edges, overlap, cross themselves or
//! carry zero-width spikes are merged into the water region they mean, the repair is reported,
//! and a dam break among them leaks nothing.
use crate::common::*;
use shallows::Simulation;
use shallows::world::region::water_area;

/// The sea box every case sits in: 12 m × 8 m, 96 m².
const BOX: &str = "[[wall]]\nloop = [[-4, -4], [8, -4], [8, 4], [-4, 4]]\n";
const BOX_AREA: f64 = 96.0;

fn land(points: &[[f64; 2]]) -> String {
    format!("[[wall]]\nloop = {}\ninterior = \"land\"\n", toml(points))
}

fn water(points: &[[f64; 2]]) -> String {
    format!("[[wall]]\nloop = {}\n", toml(points))
}

fn toml(points: &[[f64; 2]]) -> String {
    let v: Vec<String> = points
        .iter()
        .map(|p| format!("[{}, {}]", p[0], p[1]))
        .collect();
    format!("[{}]", v.join(", "))
}

fn square(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

/// Builds the scene with `walls` inside the box, water 0.3 m deep on x < 2 (a dam break into
/// the rest), checks the water region's area against `area` to 1e-9 relative, then runs 200
/// steps: no particle is ever on land and the volume is exact. Returns the repair report.
fn run(name: &str, walls: &str, area: f64) -> shallows::world::region::Repair {
    run_scene(
        name,
        &format!(
            "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.1\n[time]\nend = 1.0\n{BOX}{walls}[[fluid]]\nrectangle = {{ min = [-4, -4], max = [2, 4] }}\ndepth = 0.3\n"
        ),
        area,
    )
}

/// [`run`] for a whole scene.
fn run_scene(name: &str, text: &str, area: f64) -> shallows::world::region::Repair {
    let mut sim = Simulation::from_scene(&scene(text)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let w = sim.walls().unwrap();
    let got = water_area(w.walls());
    assert!(
        ((got - area) / area).abs() < 1e-9,
        "{name}: water area {got} against {area}"
    );
    let report = w.repair().cloned().unwrap_or_default();
    let v0 = sim.particles().total_volume();
    let n0 = sim.particles().len();
    for step in 0..=200 {
        if step % 30 == 0 {
            let on_land = particles_on_land(&sim);
            assert_eq!(
                on_land, 0,
                "{name}: {on_land} particles on land at step {step}"
            );
        }
        if step < 200 {
            sim.step(f64::INFINITY)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
    let p = sim.particles();
    assert_eq!(p.len(), n0, "{name}");
    assert!(
        ((p.total_volume() - v0) / v0).abs() < 1e-12,
        "{name}: volume {} against {v0}",
        p.total_volume()
    );
    println!(
        "{name}: water area {got} m² (expected {area}), {n0} particles, 200 steps to t = {:.2} s; {report}",
        sim.time()
    );
    report
}

#[test]
fn two_squares_sharing_an_edge_become_one_block() {
    let walls = land(&square(3.0, -1.0, 4.0, 1.0)) + &land(&square(4.0, -1.0, 5.0, 1.0));
    let r = run("two squares sharing an edge", &walls, BOX_AREA - 4.0);
    assert_eq!((r.merged, r.loops_out), (2, 2), "{r}");
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("merged") && n.contains("[[wall]] number 2")),
        "{r}"
    );
}

#[test]
fn a_row_of_fifty_buildings_sharing_walls_is_one_block() {
    // 50 buildings 3/32 m wide (exact in binary, so neighbours share their walls exactly):
    // one block 4.6875 m × 4 m.
    let walls: String = (0..50)
        .map(|k| {
            let x = 2.5 + 0.09375 * k as f64;
            land(&square(x, -2.0, x + 0.09375, 2.0))
        })
        .collect();
    let r = run("fifty buildings in a row", &walls, BOX_AREA - 4.6875 * 4.0);
    assert_eq!((r.merged, r.loops_out, r.loops_in), (50, 2, 51), "{r}");
}

#[test]
fn a_bow_tie_keeps_both_lobes() {
    // (3, −1) → (5, 1) → (5, −1) → (3, 1): two triangles of 1 m² meeting at (4, 0).
    let walls = land(&[[3.0, -1.0], [5.0, 1.0], [5.0, -1.0], [3.0, 1.0]]);
    let r = run("bow-tie", &walls, BOX_AREA - 2.0);
    assert_eq!(r.mended, 1, "{r}");
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("crosses itself at (4, 0)")),
        "{r}"
    );
}

#[test]
fn a_hole_sharing_an_edge_with_its_shell_opens_a_bay() {
    // An island 4 × 4 with a lake 2 × 2 that touches its south shore along 2 m: the lake is a
    // bay of the sea, and the island is U-shaped.
    let walls = land(&square(3.0, -2.0, 7.0, 2.0)) + &water(&square(4.0, -2.0, 6.0, 0.0));
    run(
        "hole sharing its shell's edge",
        &walls,
        BOX_AREA - 16.0 + 4.0,
    );
}

#[test]
fn a_duplicated_polygon_counts_once() {
    let s = square(3.0, -1.0, 4.0, 1.0);
    let r = run(
        "duplicated polygon",
        &(land(&s) + &land(&s)),
        BOX_AREA - 2.0,
    );
    assert_eq!(r.merged, 2, "{r}");
}

#[test]
fn a_zero_width_spike_is_dropped() {
    // A 2 × 2 island with a spike 1 m long out of its east side and back.
    let walls = land(&[
        [3.0, -1.0],
        [5.0, -1.0],
        [5.0, 0.0],
        [6.0, 0.0],
        [5.0, 0.0],
        [5.0, 1.0],
        [3.0, 1.0],
    ]);
    let r = run("zero-width spike", &walls, BOX_AREA - 4.0);
    assert_eq!(r.mended, 1, "{r}");
}

#[test]
fn an_island_in_a_lake_on_an_island_nests() {
    // An island 4.4 × 6, a lake 2.4 × 4 on it, an islet 0.8 × 0.8 in the lake; the islet
    // shares its west edge with the lake's shore, so the loops need merging.
    let walls = land(&square(2.8, -3.0, 7.2, 3.0))
        + &water(&square(3.8, -2.0, 6.2, 2.0))
        + &land(&square(3.8, -0.4, 4.6, 0.4));
    let area = BOX_AREA - 4.4 * 6.0 + 2.4 * 4.0 - 0.8 * 0.8;
    let r = run("island in a lake on an island", &walls, area);
    assert!(r.merged >= 2, "{r}");
}

#[test]
fn a_thin_wall_running_onto_land_is_clipped() {
    let walls = land(&square(3.0, -1.0, 5.0, 1.0)) + "[[wall]]\nchain = [[2.5, 0.0], [4.0, 0.0]]\n";
    let r = run("thin wall onto land", &walls, BOX_AREA - 4.0);
    assert_eq!(r.chains_clipped, 1, "{r}");
}

#[test]
fn strict_walls_refuse_what_would_be_repaired() {
    let walls = land(&square(3.0, -1.0, 4.0, 1.0)) + &land(&square(4.0, -1.0, 5.0, 1.0));
    let text = format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.1\n[time]\nend = 1.0\n[walls]\nstrict = true\n{BOX}{walls}[[fluid]]\nrectangle = {{ min = [-4, -4], max = [2, 4] }}\ndepth = 0.3\n"
    );
    let e = Simulation::from_scene(&scene(&text))
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("[[wall]] number 2") && e.contains("crosses"),
        "{e}"
    );
}

#[test]
fn valid_walls_are_used_as_written() {
    let walls = land(&square(3.0, -1.0, 4.0, 1.0));
    let r = run("one valid island", &walls, BOX_AREA - 2.0);
    assert_eq!(r, Default::default());
}

/// A lake DEM read with `nodata = "wall"` whose NODATA block (cells x ∈ [6, 9], y ∈ [3, 7],
/// its wall along the cell edges with the corners cut by half a cell) crosses the lake's own
/// shoreline ring, the square [1, 7.5] × [1, 9]: the water is the ring minus the block, 52 m²
/// − (1.5 · 4 − 2/8) m² = 46.25 m².
#[test]
fn a_nodata_hole_crossing_the_shoreline_ring_is_cut_out() {
    let dir = tmp_dir("repair-nodata");
    let mut dem = "ncols 10\nnrows 10\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -9999\n"
        .to_string();
    for r in 0..10 {
        let j = 9 - r;
        let row: Vec<&str> = (0..10)
            .map(|i| {
                if (6..=8).contains(&i) && (3..=6).contains(&j) {
                    "-9999"
                } else {
                    "0"
                }
            })
            .collect();
        dem.push_str(&row.join(" "));
        dem.push('\n');
    }
    let path = dir.join("lake.asc");
    std::fs::write(&path, dem).unwrap();
    let text = format!(
        "[terrain]\nkind = \"heightmap\"\nfile = \"{}\"\nnodata = \"wall\"\n[model]\ndx = 0.1\n[time]\nend = 1.0\n{}[[fluid]]\nrectangle = {{ min = [1, 1], max = [4, 9] }}\ndepth = 0.3\n",
        path.display(),
        water(&square(1.0, 1.0, 7.5, 9.0))
    );
    let r = run_scene(
        "NODATA hole across the shoreline",
        &text,
        52.0 - (1.5 * 4.0 - 0.25),
    );
    assert_eq!(r.merged, 2, "{r}");
    assert!(
        r.notes.iter().any(|n| n.contains("[terrain] nodata")),
        "{r}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `[terrain_walls] slope = 0.5` on the shipped Jacksboro DEM at Δx = 60 m, over a 5 km
/// window walled round: the contour of the steep bed runs onto the window's wall (over the
/// whole DEM two of its 604 contour loops touch each other near (9260, 3112); both kinds of
/// scene were refused before, for walls the program made). The walls are repaired and
/// reported, and 100 steps of water released over the window put no particle on land and
/// keep the volume.
#[test]
fn terrain_walls_on_a_real_dem_that_touch_are_repaired() {
    let text = format!(
        "[terrain]\nkind = \"heightmap\"\nfile = \"{}/terrains/jacksboro/jacksboro_fault.asc\"\n[terrain_walls]\nslope = 0.5\nregion = {{ min = [7000, 1000], max = [12000, 6000] }}\n[model]\ndx = 60.0\n[time]\nend = 1.0\n[[wall]]\nloop = [[7000, 1000], [12000, 1000], [12000, 6000], [7000, 6000]]\n[[fluid]]\nrectangle = {{ min = [7000, 1000], max = [12000, 6000] }}\ndepth = 1.0\n",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut sim = Simulation::from_scene(&scene(&text)).unwrap_or_else(|e| panic!("{e}"));
    let r = sim.walls().unwrap().repair().cloned().expect("a repair");
    assert!(r.merged >= 2 && !r.notes.is_empty(), "{r}");
    for _ in 0..100 {
        sim.step(f64::INFINITY).unwrap();
    }
    let p = sim.particles();
    assert_eq!(particles_on_land(&sim), 0);
    let balance = (p.total_volume() - sim.volume_expected()).abs() / sim.volume_start();
    assert!(balance < 1e-12, "{balance}");
    println!(
        "Jacksboro slope walls: {} particles after 100 steps; {r}",
        p.len()
    );
}
