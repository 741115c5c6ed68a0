//! Analytic solutions of the shallow water equations used as references (design.md §7).

/// Ritter's dam break over a dry bed: an infinite reservoir of depth `h0` (m) for x < `x0`,
/// released at t = 0. Returns the depth (m) at `x` and time `t` > 0 (s):
/// h = (4/9g)(√(g h0) − (x − x0)/(2t))² for x0 − t√(g h0) < x ≤ x0 + 2t√(g h0).
pub fn ritter_depth(x: f64, t: f64, h0: f64, x0: f64, g: f64) -> f64 {
    let c0 = (g * h0).sqrt();
    let xi = (x - x0) / t;
    if xi <= -c0 {
        h0
    } else if xi <= 2.0 * c0 {
        let s = c0 - 0.5 * xi;
        4.0 / (9.0 * g) * s * s
    } else {
        0.0
    }
}

/// Ritter's velocity (m/s): u = (2/3)((x − x0)/t + √(g h0)) inside the fan, 0 elsewhere.
pub fn ritter_velocity(x: f64, t: f64, h0: f64, x0: f64, g: f64) -> f64 {
    let c0 = (g * h0).sqrt();
    let xi = (x - x0) / t;
    if xi <= -c0 || xi > 2.0 * c0 {
        0.0
    } else {
        2.0 / 3.0 * (xi + c0)
    }
}

/// Position of Ritter's dry front, x0 + 2t√(g h0) (m).
pub fn ritter_front(t: f64, h0: f64, x0: f64, g: f64) -> f64 {
    x0 + 2.0 * t * (g * h0).sqrt()
}

/// For a finite reservoir [x0 − len, x0] whose back end is open (free) or a wall, the
/// leftmost x where Ritter's solution still holds at time t (m).
///
/// The back end sends a wave forward at speed c0 = √(g h0). It meets the head of Ritter's
/// rarefaction at t1 = len/(2 c0), then travels along a C+ characteristic of the fan,
/// dx/dt = u + c = (x − x0)/(3t) + 4c0/3, whose solution through (t1, x0 − len/2) is
/// x − x0 = A t^(1/3) + 2 c0 t with A = −(len/2 + 2 c0 t1) / t1^(1/3).
pub fn ritter_valid_from(t: f64, h0: f64, x0: f64, len: f64, g: f64) -> f64 {
    let c0 = (g * h0).sqrt();
    let t1 = len / (2.0 * c0);
    if t <= t1 {
        x0 - len + c0 * t
    } else {
        let a = -(0.5 * len + 2.0 * c0 * t1) / t1.cbrt();
        x0 + a * t.cbrt() + 2.0 * c0 * t
    }
}

/// Stoker's dam break over a wet bed: depth `hl` (m) for x < `x0`, `hr` < `hl` beyond, at
/// rest at t = 0. A rarefaction runs back into the reservoir and a bore forward; between them
/// lies a uniform middle state.
#[derive(Debug, Clone, Copy)]
pub struct Stoker {
    /// Reservoir depth (m).
    pub hl: f64,
    /// Downstream depth (m).
    pub hr: f64,
    /// Dam position (m).
    pub x0: f64,
    /// Gravity (m/s²).
    pub g: f64,
    /// Middle-state depth (m).
    pub hm: f64,
    /// Middle-state velocity (m/s).
    pub um: f64,
    /// Bore speed (m/s).
    pub shock_speed: f64,
}

impl Stoker {
    /// Solves for the middle state: the rarefaction gives u_m = 2(√(g h_l) − √(g h_m)), the
    /// bore's mass and momentum jumps give u_m = (h_m − h_r) √(g (h_m + h_r) / (2 h_m h_r)).
    /// The difference of the two is monotone in h_m on (h_r, h_l), so bisection is exact to
    /// round-off.
    pub fn new(hl: f64, hr: f64, x0: f64, g: f64) -> Stoker {
        let cl = (g * hl).sqrt();
        let gap = |hm: f64| {
            2.0 * (cl - (g * hm).sqrt()) - (hm - hr) * (g * (hm + hr) / (2.0 * hm * hr)).sqrt()
        };
        let (mut lo, mut hi) = (hr, hl);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if gap(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let hm = 0.5 * (lo + hi);
        let um = 2.0 * (cl - (g * hm).sqrt());
        Stoker {
            hl,
            hr,
            x0,
            g,
            hm,
            um,
            shock_speed: hm * um / (hm - hr),
        }
    }

    /// The rarefaction's head and tail and the bore at time `t` (m).
    pub fn waves(&self, t: f64) -> [f64; 3] {
        let cl = (self.g * self.hl).sqrt();
        let cm = (self.g * self.hm).sqrt();
        [
            self.x0 - cl * t,
            self.x0 + (self.um - cm) * t,
            self.x0 + self.shock_speed * t,
        ]
    }

    /// Depth (m) at `x` and time `t` > 0 (s).
    pub fn depth(&self, x: f64, t: f64) -> f64 {
        let [head, tail, shock] = self.waves(t);
        if x <= head {
            self.hl
        } else if x <= tail {
            let xi = (x - self.x0) / t;
            (2.0 * (self.g * self.hl).sqrt() - xi).powi(2) / (9.0 * self.g)
        } else if x <= shock {
            self.hm
        } else {
            self.hr
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stoker_matches_the_design_values() {
        // design.md §7: h_l = 10 m, h_r = 5 m, dam at 1000 m, t = 50 s.
        let s = Stoker::new(10.0, 5.0, 1000.0, 9.81);
        assert!((s.hm - 7.26920).abs() < 1e-5, "{}", s.hm);
        assert!((s.um - 2.91993).abs() < 1e-5, "{}", s.um);
        let [head, tail, shock] = s.waves(50.0);
        assert!((head - 504.77).abs() < 5e-3, "{head}");
        assert!((tail - 723.77).abs() < 5e-3, "{tail}");
        assert!((shock - 1467.69).abs() < 5e-3, "{shock}");
        // The fan joins both neighbouring states continuously.
        assert!((s.depth(head + 1e-9, 50.0) - 10.0).abs() < 1e-6);
        assert!((s.depth(tail - 1e-9, 50.0) - s.hm).abs() < 1e-6);
    }

    #[test]
    fn ritter_front_speed_matches_design_value() {
        // design.md §7: h0 = 1 m, front speed 6.2642 m/s.
        assert!((ritter_front(1.0, 1.0, 0.0, 9.81) - 6.2642).abs() < 1e-4);
        // At the dam, depth is 4/9 h0 and velocity 2/3 c0 for all t.
        assert!((ritter_depth(0.0, 0.3, 1.0, 0.0, 9.81) - 4.0 / 9.0).abs() < 1e-14);
        assert!(
            (ritter_velocity(0.0, 0.3, 1.0, 0.0, 9.81) - 2.0 / 3.0 * 9.81f64.sqrt()).abs() < 1e-14
        );
    }

    #[test]
    fn validity_limit_is_continuous_and_is_a_characteristic() {
        let (h0, g, len): (f64, f64, f64) = (1.0, 9.81, 2.0);
        let t1 = len / (2.0 * (g * h0).sqrt());
        let a = ritter_valid_from(t1 * (1.0 - 1e-9), h0, 0.0, len, g);
        let b = ritter_valid_from(t1 * (1.0 + 1e-9), h0, 0.0, len, g);
        assert!((a - b).abs() < 1e-8 && (a + 1.0).abs() < 1e-8);
        // dx/dt from finite differences equals u + c of the fan there.
        let t = 0.4;
        let e = 1e-6;
        let dxdt = (ritter_valid_from(t + e, h0, 0.0, len, g)
            - ritter_valid_from(t - e, h0, 0.0, len, g))
            / (2.0 * e);
        let x = ritter_valid_from(t, h0, 0.0, len, g);
        let u = ritter_velocity(x, t, h0, 0.0, g);
        let c = (g * ritter_depth(x, t, h0, 0.0, g)).sqrt();
        assert!((dxdt - (u + c)).abs() < 1e-6);
    }
}
