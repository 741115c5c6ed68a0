//! Kick-drift-kick leapfrog (design.md §6): symplectic, second order, and one force
//! evaluation per step.

use crate::step::StepLimit;
use crate::world::particles::Particles;
use rayon::prelude::*;

/// u += dt · a.
pub fn kick(p: &mut Particles, dt: f64) {
    p.u.par_iter_mut()
        .zip(p.ax.par_iter())
        .for_each(|(u, a)| *u += dt * a);
    p.v.par_iter_mut()
        .zip(p.ay.par_iter())
        .for_each(|(v, a)| *v += dt * a);
}

/// p += dt · u.
pub fn drift(p: &mut Particles, dt: f64) {
    p.x.par_iter_mut()
        .zip(p.u.par_iter())
        .for_each(|(x, u)| *x += dt * u);
    p.y.par_iter_mut()
        .zip(p.v.par_iter())
        .for_each(|(y, v)| *y += dt * v);
}

/// One reduction over the particles for the step-size limits and the finiteness check.
/// `dt` in the result is left infinite; the caller combines the limits.
pub fn limits(p: &Particles, g: f64) -> StepLimit {
    let init = StepLimit {
        dt: f64::INFINITY,
        max_wave_speed: 0.0,
        cfl_time: f64::INFINITY,
        force_time: f64::INFINITY,
        worst: 0,
        finite: true,
    };
    (0..p.len())
        .into_par_iter()
        .fold(
            || init,
            |mut acc, i| {
                let c = (g * p.h[i].max(0.0)).sqrt() + p.u[i].hypot(p.v[i]);
                let a = p.ax[i].hypot(p.ay[i]);
                let ok = c.is_finite() && a.is_finite() && p.x[i].is_finite() && p.y[i].is_finite();
                if !ok && acc.finite {
                    acc.finite = false;
                    acc.worst = i;
                }
                if acc.finite && c > acc.max_wave_speed {
                    acc.max_wave_speed = c;
                    acc.worst = i;
                }
                if c > 0.0 {
                    acc.cfl_time = acc.cfl_time.min(p.l[i] / c);
                }
                if a > 0.0 {
                    acc.force_time = acc.force_time.min((p.l[i] / a).sqrt());
                }
                acc
            },
        )
        .reduce(
            || init,
            |a, b| {
                // Deterministic: prefer the lower index on ties so 1 and 2 threads agree.
                let pick_b = (!b.finite && a.finite)
                    || (a.finite == b.finite
                        && (b.max_wave_speed > a.max_wave_speed
                            || (b.max_wave_speed == a.max_wave_speed && b.worst < a.worst)));
                let mut r = if pick_b { b } else { a };
                r.finite = a.finite && b.finite;
                r.cfl_time = a.cfl_time.min(b.cfl_time);
                r.force_time = a.force_time.min(b.force_time);
                r
            },
        )
}
