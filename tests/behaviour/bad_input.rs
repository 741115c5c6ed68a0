//! The bad-input corpus of issue 7, end to end: every malformed scene, heightmap or wall runs
//! through `shallows run` and must fail with a non-zero status, no panic, an error that names
//! the file, the place in it and a fix, and no output folder.
//!
//! The asserted pieces are the real messages (`Error::Input` prints `FILE, PLACE: PROBLEM`,
//! then `  fix: FIX`), so a message that loses its place or its fix fails here.
use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh, empty folder for one test.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shallows-bad-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A valid scene: a 1 m² body 0.5 m deep on a flat bed, run for two steps, no images.
/// Each case breaks one thing in it.
const SCENE: &str = r#"name = "bad input"
[terrain]
kind = "flat"
[model]
dx = 0.1
[time]
end = 0.02
frames = 1
[[fluid]]
rectangle = { min = [0.2, 0.2], max = [1.2, 1.2] }
depth = 0.5
[output]
png = false
gif = false
"#;

/// `SCENE` over a heightmap `FILE` (the `[terrain]` table replaced).
fn over(terrain: &str) -> String {
    SCENE.replace("kind = \"flat\"\n", terrain)
}

/// `SCENE` with `walls` (one or more `[[wall]]` tables) appended.
fn walled(walls: &str) -> String {
    format!("{SCENE}{walls}\n")
}

/// A square outline round the body of `SCENE`.
const OUTLINE: &str = "[[wall]]\nloop = [[0, 0], [1.4, 0], [1.4, 1.4], [0, 1.4]]";

/// A 10 x 10 ESRI ASCII grid of 0.2 m cells over [0, 2]², a gentle slope to the east;
/// `edit(row, line)` may change data row `row` (0 = north).
fn asc(nrows_written: usize, edit: impl Fn(usize, String) -> String) -> String {
    let mut s = "ncols 10\nnrows 10\nxllcorner 0\nyllcorner 0\ncellsize 0.2\nNODATA_value -9999\n"
        .to_string();
    for r in 0..nrows_written {
        let row: Vec<String> = (0..10).map(|c| format!("{}", c as f64 / 100.0)).collect();
        s.push_str(&edit(r, row.join(" ")));
        s.push('\n');
    }
    s
}

/// What one `shallows run` did.
struct Run {
    ok: bool,
    stderr: String,
    out: PathBuf,
}

/// Writes `text` to `dir/file` and runs `shallows run file --quiet --out out` in `dir`.
fn run(dir: &Path, file: &str, text: &str) -> Run {
    std::fs::write(dir.join(file), text).unwrap();
    run_file(dir, file)
}

fn run_file(dir: &Path, file: &str) -> Run {
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_shallows"))
        .args(["run", file, "--quiet", "--out"])
        .arg(&out)
        .current_dir(dir)
        .output()
        .unwrap();
    Run {
        ok: o.status.success(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        out,
    }
}

/// The run failed cleanly: non-zero status, no panic, an error line that contains every
/// piece (the file's name, the place, the problem), a fix line, and no output folder.
fn assert_refused(case: &str, r: &Run, pieces: &[&str], fix: &str) {
    let e = &r.stderr;
    assert!(!r.ok, "{case}: the run succeeded; stderr:\n{e}");
    assert!(!e.contains("panicked"), "{case}: panicked:\n{e}");
    assert!(e.starts_with("error: "), "{case}: no error line:\n{e}");
    for p in pieces {
        assert!(e.contains(p), "{case}: stderr lacks {p:?}:\n{e}");
    }
    let hint = e
        .split_once("\n  fix: ")
        .map(|(_, f)| f)
        .unwrap_or_else(|| panic!("{case}: no fix line:\n{e}"));
    assert!(hint.contains(fix), "{case}: fix lacks {fix:?}:\n{e}");
    assert!(
        !r.out.exists(),
        "{case}: an output folder was left behind for a scene that never ran"
    );
}

/// The bases the cases break are valid, so each failure below is the break's doing. Also:
/// repeated vertices (zero-length segments) in a wall are dropped, not an error, and a body
/// that only partly covers a heightmap runs (the bed is continued flat beyond its edge).
#[test]
fn the_valid_bases_run() {
    let dir = tmp("valid");
    std::fs::write(dir.join("dem.asc"), asc(10, |_, l| l)).unwrap();
    let cases = [
        ("flat", SCENE.to_string()),
        ("walled", walled(OUTLINE)),
        (
            "repeated vertices",
            walled(
                "[[wall]]\nloop = [[0, 0], [0, 0], [1.4, 0], [1.4, 1.4], [1.4, 1.4], [0, 1.4], [0, 0]]",
            ),
        ),
        (
            "dem",
            over("kind = \"heightmap\"\nfile = \"dem.asc\"\n")
                .replace("max = [1.2, 1.2]", "max = [2.5, 1.2]"),
        ),
    ];
    for (case, text) in cases {
        let r = run(&dir, "s.toml", &text);
        assert!(r.ok, "{case}: {}", r.stderr);
        assert!(r.out.join("summary.json").is_file(), "{case}");
        std::fs::remove_dir_all(&r.out).unwrap();
    }
}

/// Mistakes in the scene file itself: syntax, keys, types, units and values.
#[test]
fn scene_file_mistakes() {
    let dir = tmp("scene");
    // (case, scene text, pieces of the error line, piece of the fix)
    let cases: Vec<(&str, String, Vec<&str>, &str)> = vec![
        (
            "malformed TOML: unclosed bracket",
            SCENE.replace("[model]", "[model"),
            vec!["bad.toml", "line 4", "unclosed table"],
            "README.md",
        ),
        (
            "unknown key",
            SCENE.replace("dx = 0.1", "dx = 0.1\ncfl_number = 0.3"),
            vec![
                "bad.toml",
                "line 6, key [model] cfl_number",
                "unknown field `cfl_number`",
                "`cfl`",
            ],
            "check the spelling",
        ),
        (
            "unknown key in [terrain] (a PNG's size cannot be declared)",
            SCENE.replace("kind = \"flat\"", "kind = \"flat\"\nwidth = 20"),
            vec![
                "bad.toml",
                "line 4, key [terrain] width",
                "unknown field `width`",
            ],
            "check the spelling",
        ),
        (
            "unknown terrain kind",
            SCENE.replace("\"flat\"", "\"heightmp\""),
            vec!["bad.toml", "line 3, key [terrain] kind", "`heightmap`"],
            "one of the values listed",
        ),
        (
            "wrong type: a string for dx",
            SCENE.replace("dx = 0.1", "dx = \"fine\""),
            vec!["bad.toml", "line 5, key [model] dx", "expected f64"],
            "plain number",
        ),
        (
            "wrong unit: a length with its unit",
            SCENE.replace("dx = 0.1", "dx = \"5 cm\""),
            vec!["bad.toml", "line 5, key [model] dx", "string \"5 cm\""],
            "without quotes or units",
        ),
        (
            "wrong type in a [[fluid]] table",
            SCENE.replace("depth = 0.5", "depth = \"deep\""),
            vec!["bad.toml", "line 11, [[fluid]] number 1, key depth"],
            "plain number",
        ),
        (
            "wrong type: a string for a boolean",
            SCENE.replace("png = false", "png = \"no\""),
            vec![
                "bad.toml",
                "line 13, key [output] png",
                "expected a boolean",
            ],
            "png = true",
        ),
        (
            "negative dx",
            SCENE.replace("dx = 0.1", "dx = -0.1"),
            vec![
                "bad.toml",
                "line 5, key [model] dx",
                "must be a positive length",
            ],
            "dx = 0.05",
        ),
        (
            "dx in the wrong unit (millimetres for metres): too many particles",
            SCENE.replace("dx = 0.1", "dx = 0.00001"),
            vec!["bad.toml", "line 5, key [model] dx", "1.0e10 particles"],
            "unit slip",
        ),
        (
            "cfl above 1",
            SCENE.replace("dx = 0.1", "dx = 0.1\ncfl = 1.5"),
            vec![
                "bad.toml",
                "line 6, key [model] cfl",
                "cfl = 1.5 must be in (0, 1]",
            ],
            "0.25",
        ),
        (
            "a dry-edge grading finer than 1/64",
            SCENE.replace(
                "dx = 0.1",
                "dx = 0.1\ndry_edges = { band = 10, finest = 0.001 }",
            ),
            vec![
                "bad.toml",
                "line 6, key [model] dry_edges",
                "finest in [1/64, 1]",
            ],
            "band = 10.0",
        ),
        (
            "no frames",
            SCENE.replace("frames = 1", "frames = 0"),
            vec!["bad.toml", "line 8, key [time] frames", "at least 1"],
            "frames = 10",
        ),
        (
            "a negative frame count",
            SCENE.replace("frames = 1", "frames = -2"),
            vec!["bad.toml", "line 8, key [time] frames", "expected u32"],
            "README.md",
        ),
        (
            "a required key missing",
            SCENE.replace("end = 0.02\n", ""),
            vec!["bad.toml", "line 6, table [time]", "missing field `end`"],
            "add the key",
        ),
        (
            "a required table missing",
            SCENE.replace("[time]\nend = 0.02\nframes = 1\n", ""),
            vec!["bad.toml, top level: missing field `time`"],
            "add the key",
        ),
        (
            "no water",
            SCENE.replace(
                "[[fluid]]\nrectangle = { min = [0.2, 0.2], max = [1.2, 1.2] }\ndepth = 0.5\n",
                "",
            ),
            vec![
                "bad.toml, [[fluid]]",
                "no [[fluid]], [[inflow]] or [[source]] table",
            ],
            "add a body",
        ),
        (
            "depth and level both given",
            SCENE.replace("depth = 0.5", "depth = 0.5\nlevel = 1.0"),
            vec!["bad.toml", "[[fluid]] number 1", "exactly one of `depth`"],
            "depth = 1.0",
        ),
    ];
    for (case, text, pieces, fix) in &cases {
        assert_refused(case, &run(&dir, "bad.toml", text), pieces, fix);
    }
    // Not text at all.
    std::fs::write(dir.join("latin1.toml"), b"name = \"caf\xe9\"\n").unwrap();
    assert_refused(
        "a scene that is not UTF-8",
        &run_file(&dir, "latin1.toml"),
        &["latin1.toml", "line 1", "not UTF-8"],
        "UTF-8",
    );
    assert_refused(
        "a missing scene file",
        &run_file(&dir, "nowhere.toml"),
        &["nowhere.toml", "scene file not found"],
        "check the path",
    );
}

#[test]
fn a_missing_heightmap_is_named_at_the_scene_key() {
    let dir = tmp("missing-dem");
    let r = run(
        &dir,
        "s.toml",
        &over("kind = \"heightmap\"\nfile = \"dems/nowhere.asc\"\n"),
    );
    assert_refused(
        "missing heightmap",
        &r,
        &[
            "s.toml, [terrain] file",
            "heightmap file `dems/nowhere.asc` not found",
            "tried ",
        ],
        "relative path is resolved against the scene file's folder",
    );
}

#[test]
fn a_missing_wall_file_is_named_at_the_scene_key() {
    let dir = tmp("missing-wall");
    let r = run(
        &dir,
        "s.toml",
        &walled(&format!("{OUTLINE}\n[[wall]]\nfile = \"coast.json\"")),
    );
    assert_refused(
        "missing wall file",
        &r,
        &[
            "s.toml, [[wall]] number 2, key file",
            "wall file `coast.json` not found",
        ],
        "relative path is resolved against the scene file's folder",
    );
}

/// Three files named .png that are not usable PNGs: random bytes, a real PNG cut short, a
/// TIFF renamed.
#[test]
fn corrupt_pngs_are_refused() {
    let dir = tmp("png");
    let scene =
        over("kind = \"heightmap\"\nfile = \"dem.png\"\ncell_size = 0.2\nz_min = 0\nz_max = 1\n");
    // Random bytes, from a fixed-seed generator so that the case is reproducible.
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let noise: Vec<u8> = (0..4096)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 24) as u8
        })
        .collect();
    std::fs::write(dir.join("dem.png"), &noise).unwrap();
    assert_refused(
        "random bytes",
        &run(&dir, "s.toml", &scene),
        &["dem.png, bytes 1-8 (the PNG signature)", "not a PNG file"],
        "re-export the heightmap",
    );

    let img = image::GrayImage::from_fn(10, 10, |i, j| image::Luma([(i * 10 + j) as u8]));
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    std::fs::write(dir.join("dem.png"), &png).unwrap();
    assert!(run(&dir, "s.toml", &scene).ok, "the whole PNG is valid");
    std::fs::remove_dir_all(dir.join("out")).unwrap();
    std::fs::write(dir.join("dem.png"), &png[..png.len() / 2]).unwrap();
    assert_refused(
        "a PNG cut short",
        &run(&dir, "s.toml", &scene),
        &[
            "dem.png, after the 8-byte signature",
            "not a readable PNG (corrupt or cut short)",
        ],
        "re-export the heightmap",
    );

    std::fs::write(dir.join("dem.png"), b"II*\0\x08\0\0\0\0\0\0\0").unwrap();
    assert_refused(
        "a TIFF named .png",
        &run(&dir, "s.toml", &scene),
        &["dem.png, bytes 1-8", "TIFF"],
        "rename it to .tif",
    );
}

/// Holes in a DEM (NaN, or the NODATA value under the water) are refused wherever they are
/// unless the scene says what they are (`[terrain] nodata = "wall"` or `"dry"`): the solver
/// has no notion of a missing bed.
#[test]
fn holes_in_a_dem_are_refused() {
    let dir = tmp("holes");
    let scene = over("kind = \"heightmap\"\nfile = \"dem.asc\"\n");
    // Data row 8 (line 14) column 4 is `nan`.
    let nan = asc(10, |r, l| {
        if r == 7 {
            l.replace(" 0.03 ", " nan ")
        } else {
            l
        }
    });
    std::fs::write(dir.join("dem.asc"), nan).unwrap();
    assert_refused(
        "nan in a DEM",
        &run(&dir, "s.toml", &scene),
        &[
            "dem.asc, line 14, row 8 col 4",
            "1 cell(s) are NODATA (-9999) or NaN (this one is `nan`)",
            "the scene does not say what the terrain is there",
        ],
        "nodata = \"dry\"",
    );
    // Rows 8 and 9 (y from 0.2 to 0.6 m), columns 2 to 4 (x from 0.2 to 0.8 m): under the
    // body, which covers [0.2, 1.2]².
    let nodata = asc(10, |r, l| {
        if r == 7 || r == 8 {
            let mut v: Vec<&str> = l.split(' ').collect();
            v[1..4].fill("-9999");
            v.join(" ")
        } else {
            l
        }
    });
    std::fs::write(dir.join("dem.asc"), nodata).unwrap();
    assert_refused(
        "NODATA under the water",
        &run(&dir, "s.toml", &scene),
        &[
            "dem.asc, line 14, row 8 col 2",
            "6 cell(s) are NODATA (-9999) or NaN (this one is `-9999`)",
        ],
        "crop the DEM",
    );
}

#[test]
fn a_dem_with_fewer_rows_than_its_header_is_refused() {
    let dir = tmp("rows");
    std::fs::write(dir.join("dem.asc"), asc(9, |_, l| l)).unwrap();
    let r = run(
        &dir,
        "s.toml",
        &over("kind = \"heightmap\"\nfile = \"dem.asc\"\n"),
    );
    assert_refused(
        "nrows 10, 9 rows",
        &r,
        &[
            "dem.asc, line 15",
            "expected ncols x nrows = 10 x 10 = 100 values, found 90",
            "found 9 data rows of 10 values, expected nrows = 10",
        ],
        "make the header's ncols/nrows match the data",
    );
}

/// A figure-eight, written in the scene and in a rings file, and two walls that cross.
#[test]
fn crossing_walls_name_the_wall_and_its_vertices() {
    let dir = tmp("cross");
    // With `[walls] strict = true` (by default they are repaired, see below).
    let walled = |w: &str| walled(&format!("[walls]\nstrict = true\n{w}"));
    // Symmetric, so its net area is zero: once reported as "collinear".
    let eight = "[[wall]]\nloop = [[0, 0], [1.4, 1.4], [1.4, 0], [0, 1.4]]";
    assert_refused(
        "figure-eight loop",
        &run(&dir, "s.toml", &walled(eight)),
        &[
            "s.toml, [[wall]] number 1, vertices 1-2 and 3-4",
            "the wall crosses itself",
            "vertex 1 (0, 0) to vertex 2 (1.4, 1.4)",
            "at (0.7, 0.7)",
        ],
        "a figure-eight is two loops",
    );
    // Asymmetric, through the closing segment (vertex 4 back to vertex 1).
    let bow = "[[wall]]\nloop = [[0, 0], [0.5, -0.5], [1.4, 1.4], [1.4, 0]]";
    assert_refused(
        "bow-tie through the closing segment",
        &run(&dir, "s.toml", &walled(bow)),
        &[
            "s.toml, [[wall]] number 1, vertices 2-3 and 4-1",
            "from vertex 4 (1.4, 0) to vertex 1 (0, 0)",
        ],
        "must not cross itself",
    );
    std::fs::write(
        dir.join("rings.json"),
        r#"{"rings": [[[0, 0], [1.4, 0], [1.4, 1.4], [0, 1.4]], [[0.5, 0.5], [0.9, 0.9], [0.9, 0.5], [0.5, 0.9]]], "interior_is": "water"}"#,
    )
    .unwrap();
    assert_refused(
        "figure-eight in a rings file",
        &run(&dir, "s.toml", &walled("[[wall]]\nfile = \"rings.json\"")),
        &[
            "rings.json, ring 2 (read by [[wall]] number 1), vertices 1-2 and 3-4",
            "crosses itself",
        ],
        "figure-eight",
    );
    let thin = "[[wall]]\nchain = [[0.7, -0.5], [0.7, 0.5]]";
    assert_refused(
        "a thin wall through the outline",
        &run(&dir, "s.toml", &walled(&format!("{OUTLINE}\n{thin}"))),
        &[
            "s.toml, [[wall]] number 1, vertices 1-2",
            "crosses [[wall]] number 2, the segment from vertex 1 (0.7, -0.5) to vertex 2 (0.7, 0.5), at (0.7, 0)",
        ],
        "walls must not cross each other",
    );
}

/// Without `strict`, the same crossings are repaired and the run goes on, saying so on
/// stderr and in summary.json: the figure-eight becomes its two lobes, the thin wall is cut
/// where it leaves the outline.
#[test]
fn crossing_walls_are_repaired_and_reported() {
    let dir = tmp("repaired");
    for (case, walls, says) in [
        (
            "figure-eight",
            "[[wall]]\nloop = [[0, 0], [1.4, 1.4], [1.4, 0], [0, 1.4]]".to_string(),
            "[[wall]] number 1 touches or crosses itself at (0.7, 0.7)",
        ),
        (
            "thin wall through the outline",
            format!("{OUTLINE}\n[[wall]]\nchain = [[0.7, -0.5], [0.7, 0.5]]"),
            "[[wall]] number 2 runs onto land",
        ),
    ] {
        let r = run(&dir, "s.toml", &walled(&walls));
        assert!(r.ok, "{case}: {}", r.stderr);
        assert!(r.stderr.contains("walls repaired"), "{case}: {}", r.stderr);
        assert!(r.stderr.contains(says), "{case}: {}", r.stderr);
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(r.out.join("summary.json")).unwrap()).unwrap();
        let notes = summary["wall_repair"]["notes"].to_string();
        assert!(notes.contains(says), "{case}: {notes}");
        std::fs::remove_dir_all(&r.out).unwrap();
    }
}

#[test]
fn degenerate_walls_are_refused() {
    let dir = tmp("degenerate");
    let cases = [
        (
            "a chain whose points are all equal",
            "chain = [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]]",
            "a chain needs at least 2 distinct vertices",
        ),
        (
            "a chain of one point",
            "chain = [[0.5, 0.5]]",
            "a chain needs at least 2 distinct vertices",
        ),
        (
            "a loop of two distinct points and zero-length segments",
            "loop = [[0, 0], [0, 0], [1, 1], [1, 1]]",
            "a loop needs at least 3 distinct vertices, found 2",
        ),
        (
            "a loop whose points are on one line",
            "loop = [[0, 0], [1, 1], [2, 2], [3, 3]]",
            "the loop encloses no area (all vertices collinear)",
        ),
        (
            "a vertex that is not finite",
            "loop = [[0, 0], [1, nan], [2, 2]]",
            "vertex 2 is not finite",
        ),
    ];
    for (case, wall, problem) in cases {
        let r = run(&dir, "s.toml", &walled(&format!("[[wall]]\n{wall}")));
        assert_refused(
            case,
            &r,
            &["s.toml, [[wall]] number 1: ", problem],
            "fix or drop the offending vertices",
        );
    }
    std::fs::write(
        dir.join("one.json"),
        r#"{"rings": [[[0, 0], [0, 0], [0, 0]]]}"#,
    )
    .unwrap();
    assert_refused(
        "a ring of one point in a file",
        &run(&dir, "s.toml", &walled("[[wall]]\nfile = \"one.json\"")),
        &["one.json, ring 1 (read by [[wall]] number 1)", "found 1"],
        "fix or drop the offending vertices",
    );
}

/// A second body entirely outside the outline: dropped silently, it would hide a typo.
#[test]
fn fluid_outside_the_walls_is_refused() {
    let dir = tmp("outside-walls");
    let text = walled(OUTLINE).replace(
        "[output]",
        "[[fluid]]\nrectangle = { min = [5, 5], max = [6, 6] }\ndepth = 0.5\n[output]",
    );
    assert_refused(
        "a body outside the outline",
        &run(&dir, "s.toml", &text),
        &[
            "s.toml, [[fluid]] number 2",
            "no part of this body lies inside the walls",
            "x from 5 to 6, y from 5 to 6",
        ],
        "move the body inside the domain outline",
    );
}

/// A body nowhere over the heightmap would run on the edge value continued flat: refused.
#[test]
fn fluid_outside_the_heightmap_is_refused() {
    let dir = tmp("outside-dem");
    std::fs::write(dir.join("dem.asc"), asc(10, |_, l| l)).unwrap();
    // Kilometres typed as metres: the body is at x = 1200 m, the DEM covers [0, 2] m.
    let text = over("kind = \"heightmap\"\nfile = \"dem.asc\"\n").replace(
        "min = [0.2, 0.2], max = [1.2, 1.2]",
        "min = [1200, 0.2], max = [1201, 1.2]",
    );
    assert_refused(
        "a body beyond the DEM",
        &run(&dir, "s.toml", &text),
        &[
            "s.toml, [[fluid]] number 1",
            "lies wholly outside the heightmap, which covers x from 0 to 2 and y from 0 to 2 (m)",
        ],
        "check the body's coordinates against the DEM's",
    );
}
