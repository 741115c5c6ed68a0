//! The shock viscosity (`[model] shock_viscosity`, the balanced form's default) and the
//! Riemann dissipation (`[model] riemann_dissipation`) against the bore sensor that was the
//! default before them (`bore_viscosity = 1`) on Stoker's wet dam breaks at the
//! shallow depth ratios 5:1 and 20:1 (the `validate` cases, compared with Stoker's analytic
//! solution): as accurate, converging, in fewer steps; and what each takes from a smooth wave.
use shallows::scene::Scene;
use shallows::sim::Simulation;
use shallows::validate::{self, Case, Job, Mode, Row};

fn mode(name: &str) -> Mode {
    validate::modes()
        .into_iter()
        .find(|m| m.name == name)
        .unwrap_or_else(|| panic!("no mode {name}"))
}

fn run(case: Case, name: &str, dx: f64) -> Row {
    let r = validate::run(&Job {
        case,
        mode: mode(name),
        dx,
    });
    println!(
        "{} {name} dx = {dx}: L1 {:.3e}, contact {:.3e}, {} steps, {}",
        case.name(),
        r.l1,
        r.contact,
        r.steps,
        r.status
    );
    assert_eq!(r.status, "ok", "{} {name} {dx}", case.name());
    assert!(r.volume_error < 1e-12, "{}", r.volume_error);
    r
}

#[test]
fn riemann_dissipation_matches_the_bore_sensor_in_fewer_steps() {
    // Measured at Δx = 5 m: 3.06e-3 against 3.69e-3 (5:1), 4.13e-3 against 4.99e-3 (20:1),
    // in 277 / 266 steps against 529.
    bores_match_the_sensor("riemann", Some(0.7));
}

#[test]
fn shock_viscosity_matches_the_bore_sensor_in_fewer_steps() {
    // Measured at Δx = 5 m: 3.39e-3 against 3.69e-3 (5:1), 4.20e-3 against 4.99e-3 (20:1),
    // in 239 / 260 steps against 529 (its measured, capped step bound: `forces::SHOCK_CAP`).
    bores_match_the_sensor("default", Some(0.7));
}

/// `name`'s L1 on Stoker 5:1 and 20:1 at Δx = 5 m no worse than the bore sensor's,
/// converging, without a contact spike, in at most `steps` times its steps.
fn bores_match_the_sensor(name: &str, steps: Option<f64>) {
    for case in [Case::Stoker5, Case::Stoker20] {
        let coarse = run(case, name, 10.0);
        let fine = run(case, name, 5.0);
        let sensor = run(case, "sensor", 5.0);
        assert!(
            fine.l1 <= sensor.l1,
            "{} {} {}",
            case.name(),
            fine.l1,
            sensor.l1
        );
        // A bore bounds L1's order by 1; measured 1.16 / 1.02 (riemann) and 1.07 / 1.03
        // (shock) from 10 to 5 m.
        let order = (coarse.l1 / fine.l1).log2();
        assert!(order > 0.8, "{} order {order}", case.name());
        // No spike where the bodies meet: the 2 % of the left depth (riemann: 0.50 %
        // at 5:1 and 1.10 % at 20:1, against the sensor's 0.52 and 0.79 %).
        assert!(fine.contact < 0.02, "{}", fine.contact);
        if let Some(ratio) = steps {
            assert!(
                (fine.steps as f64) < ratio * sensor.steps as f64,
                "{} {} against {}",
                case.name(),
                fine.steps,
                sensor.steps
            );
        }
    }
}

/// A simulation of the scene `text`.
fn simulation(text: &str) -> Simulation {
    let scene = Scene::parse(text, std::path::Path::new("bores.toml")).expect("scene");
    Simulation::from_scene(&scene).expect("simulation")
}

/// Kinetic plus internal energy (m⁵/s² per unit width in 1D): on a flat bed, all there is.
fn e(s: &Simulation) -> f64 {
    let e = s.energy();
    e.kinetic + e.internal
}

/// The energy a 5 % hump keeps in a periodic 1D channel (20 m, 1 m deep, Δx = 0.05 m) over
/// 20 s, three crossings, with `extra` model keys: the wave is smooth, so the exact solution
/// keeps all of it until it steepens.
fn smooth_wave_energy(extra: &str) -> f64 {
    let mut sim = simulation(&format!(
        "[terrain]\nkind = \"flat\"\n[model]\ndimensions = 1\ndx = 0.05\nperiodic_x = [0.0, 20.0]\n{extra}\n[time]\nend = 20.0\n[[fluid]]\nrectangle = {{ min = [0.0, 0.0], max = [20.0, 1.0] }}\nlevel = 1.0\nhump = {{ at = [10.0, 0.5], radius = 1.0, height = 0.05 }}\n"
    ));
    let e0 = e(&sim);
    sim.advance_to(20.0).expect("runs");
    let kept = e(&sim) / e0;
    println!("{extra:?}: {kept:.4} of the energy kept");
    kept
}

/// Rusanov's c̄ term damps every compression, so a smooth wave loses most of its energy
/// (measured: 59 % kept, against 95 % with α alone); the shock viscosity, second order in
/// the jump, takes little more than α alone (94.3 %), less than the bore sensor (93.7 %).
#[test]
fn shock_viscosity_leaves_smooth_waves_and_rusanov_does_not() {
    let alpha_only = smooth_wave_energy("shock_viscosity = 0.0");
    let sensor = smooth_wave_energy("bore_viscosity = 1.0\nshock_viscosity = 0.0");
    let shock = smooth_wave_energy("");
    let rusanov = smooth_wave_energy("shock_viscosity = 0.0\nriemann_dissipation = 0.25");
    let lost = |k: f64| 1.0 - k;
    assert!(lost(shock) < 1.3 * lost(alpha_only), "{shock} {alpha_only}");
    assert!(lost(shock) <= lost(sensor), "{shock} {sensor}");
    assert!(
        lost(rusanov) > 5.0 * lost(alpha_only),
        "{rusanov} {alpha_only}"
    );
}

/// The energy a bore takes, against the jump's analytic loss. A bore of depths h_r → h_m
/// running at S into still water dissipates g h_r S (h_m − h_r)³ / (4 h_r h_m) per unit width
/// (the head loss of a hydraulic jump times its relative discharge, frame-independent), and
/// Stoker's rarefaction loses nothing, so between 30 and 50 s (after the start's transient)
/// the run's kinetic + internal energy must fall at that rate. The water's free ends are dry
/// dam breaks of their own from t = 0; what α and their fronts take is inside the measured
/// loss, so the bound bounds that too. Measured at Δx = 2.5 m (default, the shock viscosity): 1.027 / 0.995 / 0.948
/// of it at 2:1 / 5:1 / 20:1 (the bore sensor 1.027 / 0.995 / 0.908; at Δx = 10 m the
/// default 0.98 / 0.92 / 1.08). With no bore treatment the loss has no such control: 1.17 /
/// 1.03 / 1.34.
#[test]
fn a_bore_dissipates_the_energy_of_its_jump() {
    use shallows::analytic::Stoker;
    let g = 9.81;
    let loss_rate = |hr: f64, extra: &str| {
        let mut sim = simulation(&format!(
            "[terrain]\nkind = \"flat\"\n[model]\ndimensions = 1\ndx = 2.5\n{extra}\n[time]\nend = 50.0\n[[fluid]]\nrectangle = {{ min = [-1000.0, 0.0], max = [1000.0, 1.0] }}\ndepth = 10.0\n[[fluid]]\nrectangle = {{ min = [1000.0, 0.0], max = [3000.0, 1.0] }}\ndepth = {hr}\n"
        ));
        sim.advance_to(30.0).expect("runs");
        let e30 = e(&sim);
        sim.advance_to(50.0).expect("runs");
        let s = Stoker::new(10.0, hr, 1000.0, g);
        let analytic = g * hr * s.shock_speed * (s.hm - hr).powi(3) / (4.0 * hr * s.hm);
        let ratio = (e30 - e(&sim)) / (20.0 * analytic);
        println!("h_r = {hr} {extra:?}: loss rate {ratio:.4} of the jump's");
        ratio
    };
    let mut untreated: f64 = 0.0;
    for hr in [5.0, 2.0, 0.5] {
        let ratio = loss_rate(hr, "");
        assert!((ratio - 1.0).abs() < 0.08, "h_r = {hr}: {ratio}");
        untreated = untreated.max((loss_rate(hr, "shock_viscosity = 0.0") - 1.0).abs());
    }
    assert!(untreated > 0.25, "{untreated}");
}
