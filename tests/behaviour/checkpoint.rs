//! Checkpoints (issue 7): a run saved and taken up again continues bitwise as the
//! uninterrupted run, in process (every model mode) and end to end through `kill -9`.
use crate::common::*;
use shallows::Simulation;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Every particle's (id, x, y, u, v, h, V, l) in id order, as bits.
fn state_bits(sim: &Simulation) -> Vec<[u64; 8]> {
    let p = sim.particles();
    let mut out: Vec<[u64; 8]> = (0..p.len())
        .map(|i| {
            [
                p.id[i] as f64,
                p.x[i],
                p.y[i],
                p.u[i],
                p.v[i],
                p.h[i],
                p.vol[i],
                p.l[i],
            ]
            .map(f64::to_bits)
        })
        .collect();
    out.sort_unstable_by_key(|r| r[0]);
    out
}

/// Scenes that carry state between steps in every way the stepper has: adaptive supports
/// (l from the last step), Shepard areas evolved by continuity, shifts computed one step and
/// applied the next, walls with their non-penetration counters.
const SCENES: [(&str, &str); 6] = [
    (
        "adaptive, default corrections",
        "[terrain]\nkind = \"plane\"\nslope = [0.05, 0.0]\n[model]\ndx = 0.04\nperiodic_y = [0.0, 0.5]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [1.0, 0.5] }\ndepth = 1.0\n",
    ),
    (
        "Shepard height, fixed support, viscosity",
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.04\nviscosity = 0.001\nbore_viscosity = 0.5\nsmoothing = { kind = \"fixed\" }\ncorrections = { height = \"shepard\", gradient = \"corrected\", pressure = \"difference\" }\nperiodic_y = [0.0, 0.5]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [1.0, 0.5] }\ndepth = 1.0\n",
    ),
    (
        "inlet, outlet and Manning friction",
        "[terrain]\nkind = \"plane\"\nslope = [-0.04, 0.0]\n[model]\ndx = 0.1\nmanning = 0.03\n[time]\nend = 1.0\n[[wall]]\nchain = [[0, 0], [3, 0]]\n[[wall]]\nchain = [[3, 1], [0, 1]]\n[[inflow]]\nchain = [[0, 1], [0, 0]]\ndepth = 0.122\ndischarge = [[0, 0.1], [1, 0.3]]\n[[outflow]]\nchain = [[1.0, -0.5], [1.0, 1.5]]\n[[source]]\nat = [0.5, 0.5]\ndischarge = 0.01\n",
    ),
    (
        "walls with shifting",
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.04\nshifting = 0.02\n[time]\nend = 1.0\n[[wall]]\nloop = [[0.0, 0.0], [2.0, 0.3], [1.8, 1.2], [0.1, 1.0]]\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [0.8, 1.2] }\ndepth = 0.5\n",
    ),
    (
        "a bore under the shock viscosity (its step bound carried between steps)",
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.04\nbore_viscosity = 0.0\nshock_viscosity = 1.0\nperiodic_y = [0.0, 0.5]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [1.0, 0.5] }\ndepth = 1.0\n[[fluid]]\nrectangle = { min = [1.0, 0.0], max = [2.0, 0.5] }\ndepth = 0.2\n",
    ),
    (
        "splitting at a front, and a contact graded between two bodies",
        "[terrain]\nkind = \"flat\"\n[model]\ndx = 0.04\nrefinement = {}\nperiodic_y = [0.0, 0.5]\n[time]\nend = 1.0\n[[fluid]]\nrectangle = { min = [0.0, 0.0], max = [1.0, 0.5] }\ndepth = 1.0\n[[fluid]]\nrectangle = { min = [1.0, 0.0], max = [1.4, 0.5] }\ndepth = 0.3\n",
    ),
];

#[test]
fn a_snapshot_taken_up_again_continues_bitwise() {
    for (name, text) in SCENES {
        let s = scene(text);
        let mut a = Simulation::from_scene(&s).unwrap();
        a.advance_to(0.1).unwrap();
        let saved = a.snapshot();
        let mut b = Simulation::resume(&s, saved).unwrap();
        assert_eq!(
            state_bits(&a),
            state_bits(&b),
            "{name}: resumed state differs"
        );
        a.advance_to(0.3).unwrap();
        b.advance_to(0.3).unwrap();
        assert!(a.steps() > 10, "{name}: only {} steps", a.steps());
        assert_eq!(a.steps(), b.steps(), "{name}");
        assert_eq!(
            state_bits(&a),
            state_bits(&b),
            "{name}: the resumed run left the uninterrupted one"
        );
        assert_eq!(a.wall_corrections(), b.wall_corrections(), "{name}");
        assert_eq!(a.openings(), b.openings(), "{name}");
        assert_eq!(a.refinement(), b.refinement(), "{name}");
        if let Some(r) = a.refinement() {
            assert!(r.stats.splits > 0, "{name}: no split to carry over");
        }
        assert_eq!(
            a.dt_stats().unwrap().min,
            b.dt_stats().unwrap().min,
            "{name}"
        );
    }
}

fn tmp(name: &str) -> PathBuf {
    tmp_dir(&format!("ckpt-{name}"))
}

/// A walled dam break long enough (a few seconds) to be killed part way.
const KILLED: &str = r#"
name = "killed"
[terrain]
kind = "flat"
[model]
dx = 0.015
shifting = 0.02
[time]
end = 0.8
frames = 40
[[wall]]
loop = [[0.0, 0.0], [2.0, 0.3], [1.8, 1.2], [0.1, 1.0]]
[[fluid]]
rectangle = { min = [0.0, 0.0], max = [0.8, 1.2] }
depth = 0.5
[output]
png = false
gif = false
"#;

fn shallows() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shallows"))
}

fn last_csv(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("particles_0040.csv")).unwrap()
}

#[test]
fn a_run_killed_and_resumed_ends_bitwise_as_the_uninterrupted_run() {
    let dir = tmp("kill");
    std::fs::write(dir.join("s.toml"), KILLED).unwrap();
    let whole = dir.join("whole");
    let st = shallows()
        .args(["run", "s.toml", "--quiet", "--out"])
        .arg(&whole)
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(st.status.success());
    assert!(
        !whole.join("checkpoint.bin").exists(),
        "a finished run keeps no checkpoint"
    );

    let cut = dir.join("cut");
    let mut child = shallows()
        .args([
            "run",
            "s.toml",
            "--quiet",
            "--checkpoint-every",
            "3",
            "--out",
        ])
        .arg(&cut)
        .current_dir(&dir)
        .spawn()
        .unwrap();
    // Kill as soon as a checkpoint beyond frame 6 exists, well before the end.
    let ckpt = cut.join("checkpoint.bin");
    let start = std::time::Instant::now();
    loop {
        if cut.join("particles_0007.csv").exists() && ckpt.exists() {
            break;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed; lengthen the scene"
        );
        assert!(start.elapsed().as_secs() < 120, "no checkpoint after 120 s");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL: no handler runs, nothing is flushed
    child.wait().unwrap();
    assert!(
        !cut.join("particles_0040.csv").exists(),
        "the run finished before the kill; the test killed nothing"
    );
    // A half-written output left by the kill, as a killed write would leave it.
    std::fs::write(cut.join("particles_0041.csv.part"), "x,y,u,").unwrap();

    let out = shallows()
        .args(["resume", "--quiet"])
        .arg(&cut)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "resume failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        last_csv(&whole),
        last_csv(&cut),
        "the resumed run's last frame differs from the uninterrupted run's"
    );
    for k in [0, 5, 20] {
        let name = format!("particles_{k:04}.csv");
        assert_eq!(
            std::fs::read(whole.join(&name)).unwrap(),
            std::fs::read(cut.join(&name)).unwrap(),
            "{name}"
        );
    }
    let leftovers: Vec<_> = std::fs::read_dir(&cut)
        .unwrap()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "part"))
        .collect();
    assert!(leftovers.is_empty(), "partial files left: {leftovers:?}");
    assert!(!cut.join("checkpoint.bin").exists());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cut.join("summary.json")).unwrap()).unwrap();
    let whole_summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["steps"], whole_summary["steps"]);
    assert_eq!(summary["files"], whole_summary["files"]);
    assert_eq!(summary["volume_end"], whole_summary["volume_end"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_refuses_a_changed_scene_and_a_folder_without_checkpoint() {
    let dir = tmp("refuse");
    std::fs::write(
        dir.join("s.toml"),
        KILLED.replace("frames = 40", "frames = 4"),
    )
    .unwrap();
    let none = shallows()
        .args(["resume", "--quiet"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!none.status.success());
    let e = String::from_utf8_lossy(&none.stderr);
    assert!(
        e.contains("checkpoint.bin") && e.contains("--checkpoint-every"),
        "{e}"
    );

    // A checkpoint from a real run (written in process, then the scene edited).
    let s = shallows::Scene::load(dir.join("s.toml")).unwrap();
    let mut sim = Simulation::from_scene(&s).unwrap();
    sim.step(f64::INFINITY).unwrap();
    let ck = shallows::output::checkpoint::Checkpoint {
        scene_file: std::fs::canonicalize(dir.join("s.toml")).unwrap(),
        scene_digest: shallows::output::checkpoint::digest(&serde_json::to_vec(&s).unwrap()),
        next_frame: 1,
        every: 1,
        files: Vec::new(),
        wall_time: 0.0,
        render: ([0.0, 0.0, 2.0, 1.2], 0.5),
        steepest_wet_slope: 0.0,
        state: sim.snapshot(),
    };
    shallows::output::checkpoint::write(&dir.join("checkpoint.bin"), &ck).unwrap();
    std::fs::write(
        dir.join("s.toml"),
        KILLED.replace("frames = 40", "frames = 5"),
    )
    .unwrap();
    let changed = shallows()
        .args(["resume", "--quiet"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!changed.status.success());
    let e = String::from_utf8_lossy(&changed.stderr);
    assert!(e.contains("s.toml") && e.contains("changed since"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
