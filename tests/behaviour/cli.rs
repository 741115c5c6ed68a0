//! The `shallows` command end to end: outputs of a run, and errors on bad input.
use std::path::PathBuf;
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shallows-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const SCENE: &str = r#"
name = "cli test"
[terrain]
kind = "plane"
slope = [0.01, 0.0]
[model]
dx = 0.1
viscosity = 0.001
[time]
end = 0.2
frames = 2
[[fluid]]
rectangle = { min = [0, 0], max = [1, 1] }
depth = 0.5
[output]
image_size = 200
"#;

#[test]
fn run_writes_frames_csv_and_summary() {
    let dir = tmp("run");
    std::fs::write(dir.join("s.toml"), SCENE).unwrap();
    let out = dir.join("out");
    let st = Command::new(env!("CARGO_BIN_EXE_shallows"))
        .args(["run", "s.toml", "--quiet", "--out"])
        .arg(&out)
        .current_dir(&dir)
        .status()
        .unwrap();
    assert!(st.success());
    for f in [
        "frame_0000.png",
        "frame_0002.png",
        "particles_0002.csv",
        "summary.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("particles_0002.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("x,y,u,v,h,V,d"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["particles"].as_u64().unwrap() as usize, rows.len());
    // The CSV's volumes add up to the 1 m² × 0.5 m body, and so does the summary.
    let vol: f64 = rows.iter().map(|r| r[5]).sum();
    assert!((vol - 0.5).abs() < 1e-12, "{vol}");
    assert!((summary["volume_end"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    assert_eq!(summary["status"], "completed");
    // Slope on, viscosity on: the scene asked for both.
    assert_eq!(summary["terms"]["terrain_slope"], true);
    assert_eq!(summary["terms"]["viscosity"], true);
    assert!((summary["time"].as_f64().unwrap() - 0.2).abs() < 1e-15);
    let img = image::open(out.join("frame_0002.png")).unwrap();
    assert!(img.width() >= 200 && img.height() >= 200);
    // No temporary files left behind.
    assert!(
        std::fs::read_dir(&out).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".part"))
    );
}

#[test]
fn flat_bed_without_viscosity_skips_those_terms() {
    let dir = tmp("terms");
    let scene = SCENE
        .replace("kind = \"plane\"\nslope = [0.01, 0.0]", "kind = \"flat\"")
        .replace(
            "viscosity = 0.001\n",
            "artificial_viscosity = 0.0\nshock_viscosity = 0.0\n",
        );
    std::fs::write(dir.join("s.toml"), scene).unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_shallows"))
        .args(["run", "s.toml", "--quiet", "--out", "o"])
        .current_dir(&dir)
        .status()
        .unwrap();
    assert!(st.success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("o/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["terms"]["terrain_slope"], false);
    assert_eq!(summary["terms"]["viscosity"], false);
}

#[test]
fn bad_scene_fails_with_file_line_and_key() {
    let dir = tmp("bad");
    std::fs::write(
        dir.join("bad.toml"),
        SCENE.replace("dx = 0.1", "dx = 0.1\ncfl_number = 0.3"),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_shallows"))
        .args(["run", "bad.toml", "--out", "o"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("line 8") && err.contains("cfl_number"),
        "{err}"
    );
    assert!(
        !dir.join("o").exists(),
        "no output folder for a scene that never ran"
    );

    let out = Command::new(env!("CARGO_BIN_EXE_shallows"))
        .args(["run", "missing.toml"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.toml"));
}

/// `shallows render DIR` rebuilds a deleted frame from the run's CSVs. The heights and supports
/// are recomputed from the saved positions and volumes (iterated to convergence, where the run
/// took two Newton sweeps a step), so a pixel may round the other way, by one level at most;
/// measured: 4 of 222 720 bytes. The field files and GIF the scene asks for appear too.
#[test]
fn render_rebuilds_frames_from_a_finished_run() {
    let dir = tmp("render");
    let scene = SCENE.replace("[output]\n", "[output]\nfields = true\noblique = true\n");
    std::fs::write(dir.join("s.toml"), scene).unwrap();
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_shallows"))
            .args(args)
            .current_dir(&dir)
            .status()
            .unwrap()
            .success()
    };
    assert!(run(&["run", "s.toml", "--quiet", "--out", "o"]));
    let original = image::open(dir.join("o/frame_0002.png")).unwrap().to_rgb8();
    for f in [
        "oblique_0002.png",
        "depth_0002.asc",
        "surface_0002.json",
        "animation.gif",
    ] {
        assert!(dir.join("o").join(f).is_file(), "{f} missing");
    }
    std::fs::remove_file(dir.join("o/frame_0002.png")).unwrap();
    assert!(run(&["render", "o"]));
    let again = image::open(dir.join("o/frame_0002.png")).unwrap().to_rgb8();
    assert_eq!(original.dimensions(), again.dimensions());
    let (a, b) = (original.as_raw(), again.as_raw());
    let differing = a.iter().zip(b).filter(|(x, y)| x != y).count();
    let max = a
        .iter()
        .zip(b)
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0);
    println!(
        "re-rendered frame: {differing} of {} bytes differ, by at most {max}",
        a.len()
    );
    assert!(max <= 1, "a pixel differs by {max} levels");
    assert!(differing * 1000 < a.len(), "{differing} bytes differ");
    // A folder that is not a run is a clear error that says what to do.
    let out = Command::new(env!("CARGO_BIN_EXE_shallows"))
        .args(["render", "."])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("summary.json") && err.contains("shallows run"),
        "{err}"
    );
}

/// A reader that stops early (`shallows validate | head -1`) ends the program quietly,
/// without a panic about a broken pipe, and with the status a closed pipe gives.
#[test]
fn a_closed_stdout_ends_the_program_without_a_panic() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let out = std::env::temp_dir().join(format!("shallows-cli-{}-pipe", std::process::id()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_shallows"))
        .args(["validate", "--quick", "--only", "lake_hump", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.contains("lake_hump"), "{first}");
    // The reader is dropped here: the pipe closes after the first line.
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(
            result.status.signal(),
            Some(libc::SIGPIPE),
            "{:?}",
            result.status
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// Water on a bed steeper than 45° (a plane of slope 1.5, 56°) runs, but the run says the bed
/// is outside the model's validity, and summary.json records the slope.
#[test]
fn a_bed_steeper_than_45_degrees_is_reported() {
    let dir = tmp("steep");
    std::fs::write(
        dir.join("steep.toml"),
        "[terrain]\nkind = \"plane\"\nslope = [1.5, 0.0]\n[model]\ndx = 0.1\n[time]\nend = 0.05\nframes = 1\n[[fluid]]\nrectangle = { min = [0, 0], max = [1, 1] }\ndepth = 0.2\n",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_shallows"))
        .args(["run", "steep.toml", "--out", "o", "--quiet"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("as steep as 1.50") && err.contains("56°"),
        "{err}"
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("o/summary.json")).unwrap()).unwrap();
    assert!((summary["steepest_wet_slope"].as_f64().unwrap() - 1.5).abs() < 1e-12);
}

/// `bench --scene` times a scene's steps apart from its set-up and writes what it measured:
/// the steps asked for, the particles, and a mean step that is the simulated time over them.
#[test]
fn bench_times_a_scene() {
    let dir = tmp("bench-scene");
    std::fs::write(dir.join("s.toml"), SCENE).unwrap();
    let json = dir.join("bench.json");
    let out = Command::new(env!("CARGO_BIN_EXE_shallows"))
        .args([
            "bench",
            "--scene",
            "s.toml",
            "--steps",
            "3",
            "--thread-counts",
            "1",
        ])
        .arg("--json")
        .arg(&json)
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let runs: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let r = &runs[0];
    assert_eq!(r["steps"], 3);
    assert_eq!(r["wall_segments"], 0);
    // The water the scene generates, all of it timed (nothing leaves a closed square).
    let scene = shallows::Scene::load(dir.join("s.toml")).unwrap();
    let generated = shallows::Simulation::from_scene(&scene)
        .unwrap()
        .particles()
        .len();
    let n = r["particles"].as_u64().unwrap();
    assert_eq!(n, generated as u64);
    let (ms, rate) = (
        r["seconds_per_step"].as_f64().unwrap(),
        r["particle_steps_per_second"].as_f64().unwrap(),
    );
    assert!(
        (rate * ms / n as f64 - 1.0).abs() < 1e-9,
        "{rate} particle-steps/s at {ms} s/step"
    );
    // The CFL step of water 0.5 m deep: at most cfl·l/√(g h), with cfl = 0.25 and the
    // support at most max_ratio = 4 times l₀ = 0.13 m.
    let dt = r["mean_dt"].as_f64().unwrap();
    assert!(
        dt > 0.0 && dt <= 0.25 * 4.0 * 0.13 / (9.81f64 * 0.5).sqrt(),
        "mean step {dt} s"
    );

    let bad = Command::new(env!("CARGO_BIN_EXE_shallows"))
        .args(["bench", "--scene", "missing.toml"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("missing.toml") && err.contains("fix:"),
        "{err}"
    );
}
