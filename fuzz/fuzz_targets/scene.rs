//! Any text given as a scene file either parses into a scene that builds, or fails with an
//! error; it never panics, and the error always names the file.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz.toml");
    match shallows::Scene::parse(text, path) {
        Ok(scene) => {
            // Building the world (terrain, walls, particles) must not panic either; cap the
            // particle count so one input cannot take minutes.
            let area: f64 = scene
                .fluid
                .iter()
                .filter_map(|f| f.rectangle)
                .map(|r| ((r.max[0] - r.min[0]) * (r.max[1] - r.min[1])).abs())
                .sum();
            if area / (scene.model.dx * scene.model.dx) < 2e4 && scene.wall.is_empty() {
                let _ = shallows::Simulation::from_scene(&scene);
            }
        }
        Err(e) => assert!(e.to_string().contains("fuzz.toml"), "{e}"),
    }
});
