use shallows::analytic::*;
use shallows::scene::Scene;
use shallows::Simulation;
use std::path::Path;

#[test]
#[ignore]
fn probe() {
    for &dx in &[0.05, 0.025] {
    for &(ratio, visc, sm) in &[(1.3, 0.0, "fixed"), (1.3, 0.0, "adaptive"), (1.3, 0.001, "adaptive")] {
        let extra = if sm == "adaptive" { ", max_ratio = 4.0 " } else { "" };
        let text = format!(r#"
[terrain]
kind = "flat"
[model]
dx = {dx}
smoothing_ratio = {ratio}
viscosity = {visc}
smoothing = {{ kind = "{sm}"{extra} }}
periodic_y = [0.0, 0.5]
[time]
end = 0.4
[[fluid]]
rectangle = {{ min = [0, 0], max = [2, 0.5] }}
depth = 1.0
"#);
        let s = Scene::parse(&text, Path::new("x")).unwrap();
        let mut sim = Simulation::from_scene(&s).unwrap();
        for t in [0.1, 0.4] {
            sim.advance_to(t).unwrap();
            let x0 = ritter_valid_from(t, 1.0, 2.0, 2.0, 9.81);
            let x1 = ritter_front(t, 1.0, 2.0, 9.81);
            let n = 400;
            let mut err = 0.0;
            for k in 0..n {
                let x = x0 + (x1 - x0) * (k as f64 + 0.5) / n as f64;
                err += (sim.height_at(x, 0.25) - ritter_depth(x, t, 1.0, 2.0, 9.81)).abs();
            }
            let front = sim.particles().x.iter().cloned().fold(f64::MIN, f64::max);
            println!("{sm} dx {dx} ratio {ratio} visc {visc} t {t}: mean err {:.4} steps {} front {front:.3} vs {x1:.3}", err / n as f64, sim.steps());
        }
    }
    }
}

#[test]
#[ignore]
fn probe1d() {
    for &dx in &[0.02, 0.01, 0.005] {
    for sm in ["adaptive\", max_ratio = 8", "adaptive\", max_ratio = 32"] {
        let text = format!(r#"
[terrain]
kind = "flat"
[model]
dimensions = 1
dx = {dx}
smoothing = {{ kind = "{sm} }}
[time]
end = 0.4
[[fluid]]
rectangle = {{ min = [0, 0], max = [2, 0.5] }}
depth = 1.0
"#);
        let s = Scene::parse(&text, Path::new("x")).unwrap();
        let mut sim = Simulation::from_scene(&s).unwrap();
        for t in [0.1, 0.4] {
            sim.advance_to(t).unwrap();
            let x0 = ritter_valid_from(t, 1.0, 2.0, 2.0, 9.81);
            let x1 = ritter_front(t, 1.0, 2.0, 9.81);
            let n = 400;
            let mut err = 0.0;
            for k in 0..n {
                let x = x0 + (x1 - x0) * (k as f64 + 0.5) / n as f64;
                err += (sim.height_at(x, 0.0) - ritter_depth(x, t, 1.0, 2.0, 9.81)).abs();
            }
            let front = sim.particles().x.iter().cloned().fold(f64::MIN, f64::max);
            println!("1D {sm} dx {dx} t {t}: mean err {:.4} steps {} front {front:.3} vs {x1:.3}", err / n as f64, sim.steps());
        }
    }
    }
}
