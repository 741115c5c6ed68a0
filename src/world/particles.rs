//! The fluid particles, stored as a structure of arrays.
//!
//! Each particle i carries a horizontal position p_i (m), a depth-averaged velocity u_i (m/s)
//! and a constant volume V_i (m³). Its fluid height h_i (m) and acceleration a_i (m/s²) are
//! recomputed every step. The arrays are reordered into cell order by the neighbour search,
//! so a particle's index is not stable between steps: `id` is.

/// Structure of arrays; every vector has the same length.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    /// Position, x (m).
    pub x: Vec<f64>,
    /// Position, y (m).
    pub y: Vec<f64>,
    /// Velocity, x (m/s).
    pub u: Vec<f64>,
    /// Velocity, y (m/s).
    pub v: Vec<f64>,
    /// Volume V_i (m³), constant in time.
    pub vol: Vec<f64>,
    /// Fluid height h_i (m), E3 or its corrected form.
    pub h: Vec<f64>,
    /// Kernel support radius l_i (m): the scene's l, or adapted as l ∝ √(V_i/h_i).
    pub l: Vec<f64>,
    /// Grad-h correction Ω_i of the variable-smoothing model (1 when l is fixed).
    pub omega: Vec<f64>,
    /// Area A_i (m²) evolved by continuity, for the Shepard height E7 (else unused).
    pub area: Vec<f64>,
    /// Velocity divergence ∇·u_i (1/s), for the continuity of `area`.
    pub div: Vec<f64>,
    /// Acceleration, x (m/s²).
    pub ax: Vec<f64>,
    /// Acceleration, y (m/s²).
    pub ay: Vec<f64>,
    /// Reference depth d_i (m): where h_i = d_i an adaptive support is the base support l,
    /// and elsewhere l_i = l (d_i/h_i)^{1/D} (Vacondio et al. 2013, relative to each particle:
    /// for a particle on the lattice, V = d Δx², it is their l = η √(V/h)). It is the depth a
    /// particle was generated at, or the depth generation to a level filled it to.
    pub depth0: Vec<f64>,
    /// Identity of the particle, stable under reordering.
    pub id: Vec<u32>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Appends a particle with height `h` (m), support radius 0 (set by the solver).
    pub fn push(&mut self, p: [f64; 2], vel: [f64; 2], vol: f64, h: f64) {
        self.l.push(0.0);
        self.omega.push(1.0);
        self.area.push(if h > 0.0 { vol / h } else { 0.0 });
        self.div.push(0.0);
        self.id.push(self.x.len() as u32);
        self.x.push(p[0]);
        self.y.push(p[1]);
        self.u.push(vel[0]);
        self.v.push(vel[1]);
        self.vol.push(vol);
        self.h.push(h);
        self.ax.push(0.0);
        self.ay.push(0.0);
        self.depth0.push(h);
    }

    /// How many f64 arrays a particle has.
    pub const COLUMNS: usize = 13;

    /// Every f64 array, in a fixed order (x, y, u, v, V, h, l, Ω, A, ∇·u, a_x, a_y, d): what
    /// a checkpoint writes and memory reports count.
    pub fn columns(&self) -> [&Vec<f64>; Self::COLUMNS] {
        [
            &self.x,
            &self.y,
            &self.u,
            &self.v,
            &self.vol,
            &self.h,
            &self.l,
            &self.omega,
            &self.area,
            &self.div,
            &self.ax,
            &self.ay,
            &self.depth0,
        ]
    }

    /// Every f64 array, for the operations that treat them alike (reorder, filter, shrink);
    /// a new per-particle quantity added here is carried through all of them.
    fn columns_mut(&mut self) -> [&mut Vec<f64>; Self::COLUMNS] {
        [
            &mut self.x,
            &mut self.y,
            &mut self.u,
            &mut self.v,
            &mut self.vol,
            &mut self.h,
            &mut self.l,
            &mut self.omega,
            &mut self.area,
            &mut self.div,
            &mut self.ax,
            &mut self.ay,
            &mut self.depth0,
        ]
    }

    /// Returns the arrays' spare capacity: generation pushes particle by particle, and the
    /// doubling growth of a Vec can leave up to half of each array unused.
    pub fn shrink_to_fit(&mut self) {
        for a in self.columns_mut() {
            a.shrink_to_fit();
        }
        self.id.shrink_to_fit();
    }

    /// Bytes held by the arrays (their capacity), for memory reports.
    pub fn heap_bytes(&self) -> usize {
        self.columns()
            .iter()
            .map(|a| a.capacity() * 8)
            .sum::<usize>()
            + self.id.capacity() * 4
    }

    /// Total fluid volume Σ V_i (m³), summed in a fixed order for reproducibility.
    pub fn total_volume(&self) -> f64 {
        // Kahan summation: with 10⁶ particles the plain sum loses ~1e-12 relative.
        let (mut s, mut c) = (0.0f64, 0.0f64);
        for &v in &self.vol {
            let y = v - c;
            let t = s + y;
            c = (t - s) - y;
            s = t;
        }
        s
    }

    /// Keeps the particles whose `keep` entry is true, in order (outflow removes particles
    /// this way between the drift and the evaluation of a step).
    pub fn retain(&mut self, keep: &[bool]) {
        debug_assert_eq!(keep.len(), self.len());
        fn filter<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                keep[k - 1]
            });
        }
        for a in self.columns_mut() {
            filter(a, keep);
        }
        filter(&mut self.id, keep);
    }

    /// Applies a gather permutation to every array: `new[k] = old[perm[k]]`.
    /// `scratch` is reused so that the step allocates nothing once warmed up.
    pub fn permute(&mut self, perm: &[u32], scratch: &mut Vec<f64>) {
        use rayon::prelude::*;
        let n = self.len();
        debug_assert_eq!(perm.len(), n);
        scratch.resize(n, 0.0);
        for a in self.columns_mut() {
            scratch
                .par_iter_mut()
                .zip(perm.par_iter())
                .for_each(|(s, &p)| *s = a[p as usize]);
            std::mem::swap(a, scratch);
        }
        // ids are u32: gather through the f64 scratch exactly (u32 fits in f64).
        scratch
            .par_iter_mut()
            .zip(perm.par_iter())
            .for_each(|(s, &p)| *s = self.id[p as usize] as f64);
        self.id
            .par_iter_mut()
            .zip(scratch.par_iter())
            .for_each(|(d, &s)| *d = s as u32);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permute_moves_every_array_together() {
        let mut p = Particles::default();
        for i in 0..5 {
            let f = i as f64;
            p.push([f, 10.0 + f], [20.0 + f, 30.0 + f], 40.0 + f, 50.0 + f);
        }
        let mut s = Vec::new();
        p.permute(&[3, 0, 4, 1, 2], &mut s);
        assert_eq!(p.id, vec![3, 0, 4, 1, 2]);
        for k in 0..5 {
            let f = p.id[k] as f64;
            assert_eq!(
                [p.x[k], p.y[k], p.u[k], p.v[k], p.vol[k], p.h[k]],
                [f, 10.0 + f, 20.0 + f, 30.0 + f, 40.0 + f, 50.0 + f]
            );
        }
        assert_eq!(p.total_volume(), 40.0 * 5.0 + 10.0);
    }
}
