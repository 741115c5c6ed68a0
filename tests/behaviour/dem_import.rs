//! Imported real terrains (issue 8): a GeoTIFF in UTM coordinates, and NODATA cells that a
//! scene makes walls or dry land.
use shallows::world::heightmap::Heightmap;
use shallows::world::terrain::Terrain;
use shallows::world::terrain_walls::nodata_walls;
use shallows::world::walls::Walls;
use shallows::{Scene, Simulation};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shallows-dem-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn olinda(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("terrains/olinda")
        .join(name)
}

/// A reservoir 35 m above sea level in the hills behind Olinda, given in UTM 25S metres,
/// over the DEM `dem`.
fn olinda_scene(dir: &Path, dem: &Path) -> Scene {
    let text = format!(
        r#"[terrain]
kind = "heightmap"
file = "{}"
[model]
dx = 50.0
viscosity = 5.0
corrections = {{ height = "sum", gradient = "plain", pressure = "non_difference" }}
[time]
end = 2.0
[[fluid]]
rectangle = {{ min = [290300.0, 9115300.0], max = [291800.0, 9116800.0] }}
level = 35.0
"#,
        dem.display()
    );
    let p = dir.join("olinda_utm.toml");
    std::fs::write(&p, text).unwrap();
    Scene::load(&p).unwrap()
}

/// The GeoTIFF keeps its UTM georeferencing; the simulation works relative to a local
/// origin (the body's SW corner rounded down to whole km) and places the bed, the
/// particles and the water exactly where the DEM has them.
#[test]
fn a_geotiff_scene_in_utm_runs_in_local_coordinates() {
    let dir = tmp("utm");
    let tif = olinda("olinda_dem_utm25s.tif");
    let mut sim = Simulation::from_scene(&olinda_scene(&dir, &tif)).unwrap();
    let o = sim.origin();
    assert_eq!(o, [290_000.0, 9_115_000.0]);
    let dem = Heightmap::from_geotiff(&tif).unwrap();
    let p = sim.particles();
    assert!(p.len() > 100, "{} particles", p.len());
    for i in 0..p.len() {
        let (x, y) = (p.x[i], p.y[i]);
        // Local: within the body, 300 m to 1800 m from the local origin.
        assert!(
            (250.0..1850.0).contains(&x) && (250.0..1850.0).contains(&y),
            "particle {i} at ({x}, {y})"
        );
        // The moved bed is the DEM's bed at the particle's UTM position.
        let b = sim.terrain().elevation(x, y);
        assert!((b - dem.elevation(x + o[0], y + o[1])).abs() < 1e-9);
        assert!(b < 35.0);
    }
    let Terrain::Grid(local) = sim.terrain() else {
        panic!("not a grid")
    };
    let (e, g) = (local.extent(), dem.extent());
    assert!((e[0] + o[0] - g[0]).abs() < 1e-9 && (e[1] + o[1] - g[1]).abs() < 1e-9);
    // The same DEM as an ESRI ASCII grid with the UTM corner gives the same particles.
    let asc =
        Simulation::from_scene(&olinda_scene(&dir, &olinda("olinda_dem_native.asc"))).unwrap();
    assert_eq!(asc.origin(), o);
    assert_eq!(asc.particles().len(), p.len());
    let dmax = (0..p.len()).fold(0.0f64, |m, i| {
        m.max((asc.particles().x[i] - p.x[i]).abs())
            .max((asc.particles().y[i] - p.y[i]).abs())
            .max((asc.particles().h[i] - p.h[i]).abs())
    });
    eprintln!(
        "olinda UTM scene: {} particles, origin {o:?}; tif vs native asc: max |d position|, |d h| = {dmax:e} m",
        p.len()
    );
    assert!(dmax < 1e-6, "{dmax}");
    sim.advance_to(2.0).unwrap();
    let p = sim.particles();
    assert!((0..p.len()).all(|i| p.x[i].is_finite() && p.h[i].is_finite()));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A flat 3 m x 3 m basin of 0.1 m cells, walled round, with a 0.6 m x 0.6 m block of NODATA
/// (x from 1.8 to 2.4 m, y from 1.2 to 1.8 m) in the path of a dam break.
const BLOCK: [f64; 4] = [1.8, 1.2, 2.4, 1.8];

fn dam_break(dir: &Path, nodata: &str) -> std::result::Result<Simulation, shallows::Error> {
    let mut asc =
        "ncols 30\nnrows 30\nxllcorner 0\nyllcorner 0\ncellsize 0.1\nNODATA_value -9999\n"
            .to_string();
    for r in 0..30 {
        let j = 29 - r;
        let row: Vec<&str> = (0..30)
            .map(|i| {
                if (18..24).contains(&i) && (12..18).contains(&j) {
                    "-9999"
                } else {
                    "0"
                }
            })
            .collect();
        asc.push_str(&row.join(" "));
        asc.push('\n');
    }
    std::fs::write(dir.join("basin.asc"), asc).unwrap();
    let text = format!(
        r#"[terrain]
kind = "heightmap"
file = "basin.asc"
{nodata}
[model]
dx = 0.05
[time]
end = 1.0
[[wall]]
loop = [[0.05, 0.05], [2.95, 0.05], [2.95, 2.95], [0.05, 2.95]]
[[fluid]]
rectangle = {{ min = [0.1, 0.1], max = [1.4, 2.9] }}
depth = 0.3
"#
    );
    let p = dir.join("basin.toml");
    std::fs::write(&p, text).unwrap();
    Simulation::from_scene(&Scene::load(&p)?)
}

/// Particles inside the NODATA block, shrunk by half a cell (the walls cut its corners).
fn in_block(sim: &Simulation) -> usize {
    let p = sim.particles();
    let m = 0.05;
    (0..p.len())
        .filter(|&i| {
            p.x[i] > BLOCK[0] + m
                && p.x[i] < BLOCK[2] - m
                && p.y[i] > BLOCK[1] + m
                && p.y[i] < BLOCK[3] - m
        })
        .count()
}

/// `nodata = "wall"`: the block is walled off, and a dam break flowing round it (1 s, the
/// front past the block) never enters it. With `nodata = "dry"` the same flow runs over the filled bed, into the block.
/// Without the key the scene is refused, with both policies in the fix.
#[test]
fn nodata_cells_are_walls_or_dry_land_as_the_scene_says() {
    let dir = tmp("nodata");
    let e = dam_break(&dir, "").err().expect("refused").to_string();
    for piece in [
        "basin.asc, line 19, row 13 col 19",
        "36 cell(s) are NODATA (-9999) or NaN",
        "nodata = \"wall\"",
        "nodata = \"dry\"",
    ] {
        assert!(e.contains(piece), "{e:?} lacks {piece:?}");
    }

    let mut walled = dam_break(&dir, "nodata = \"wall\"").unwrap();
    let island = nodata_walls(walled.terrain(), 0.05, Path::new("basin.toml")).unwrap();
    assert_eq!(island.len(), 1, "one loop round the block");
    assert_eq!(
        walled.walls().unwrap().walls().len(),
        2,
        "outline and block"
    );
    let island = Walls::new(island);
    walled.advance_to(1.0).unwrap();
    let p = walled.particles();
    // The water reached the block and went round it: there are particles beyond it.
    let beyond = (0..p.len()).filter(|&i| p.x[i] > BLOCK[2]).count();
    let outside = (0..p.len())
        .filter(|&i| !island.contains([p.x[i], p.y[i]]))
        .count();
    eprintln!(
        "nodata = wall, t = 1 s: {} particles, {beyond} east of the block, {} in the block, {outside} inside its wall loop, {} wall corrections",
        p.len(),
        in_block(&walled),
        walled.wall_corrections()
    );
    assert!(beyond > 0);
    assert_eq!(in_block(&walled), 0);
    assert_eq!(outside, 0);

    let mut dry = dam_break(&dir, "nodata = \"dry\"").unwrap();
    assert!(dry.walls().unwrap().walls().len() == 1, "only the outline");
    dry.advance_to(1.0).unwrap();
    eprintln!(
        "nodata = dry, t = 1 s: {} particles in the block",
        in_block(&dry)
    );
    assert!(in_block(&dry) > 0, "the dry block is ordinary land");
    let _ = std::fs::remove_dir_all(&dir);
}
