//! The Riemann dissipation (`[model] riemann_dissipation`) against the bore sensor on
//! Stoker's wet dam breaks at the shallow depth ratios 5:1 and 20:1 (the `validate` cases,
//! compared with Stoker's analytic solution): as accurate or more, converging, in fewer steps.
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
    for case in [Case::Stoker5, Case::Stoker20] {
        let coarse = run(case, "riemann", 10.0);
        let fine = run(case, "riemann", 5.0);
        let sensor = run(case, "default", 5.0);
        // Measured at Δx = 5 m: 3.06e-3 against 3.69e-3 (5:1), 4.13e-3 against 4.99e-3
        // (20:1). The Rusanov dissipation may not be worse than the sensor's.
        assert!(
            fine.l1 <= sensor.l1,
            "{} {} {}",
            case.name(),
            fine.l1,
            sensor.l1
        );
        // A bore bounds L1's order by 1; measured 1.16 (5:1) and 1.02 (20:1) from 10 to 5 m.
        let order = (coarse.l1 / fine.l1).log2();
        assert!(order > 0.8, "{} order {order}", case.name());
        // No spike where the bodies meet: the 2 % of the left depth (measured 0.50 %
        // at 5:1 and 1.10 % at 20:1, against the sensor's 0.52 and 0.79 %).
        assert!(fine.contact < 0.02, "{}", fine.contact);
        // The sensor's viscosity limits the step (its bound takes the whole coefficient); the
        // Rusanov term's bound, β l (c + 2|u|), does not.
        assert!(
            (fine.steps as f64) < 0.7 * sensor.steps as f64,
            "{} {} against {}",
            case.name(),
            fine.steps,
            sensor.steps
        );
    }
}
