use nalgebra::SVector;

/// The primal-dual point the solver works on: it holds the solution after a solve and the
/// warm start for the next one.
///
/// Storage is allocated once for the solver's capacity; a problem of horizon `N` uses the
/// first `N + 1` states and `N` controls.
#[derive(Debug)]
pub struct Iterate<const NX: usize, const NU: usize> {
    pub(crate) horizon: usize,
    pub(crate) num_path: usize,
    pub(crate) x: Vec<SVector<f64, NX>>,
    pub(crate) u: Vec<SVector<f64, NU>>,
    /// Costates: `lam[k]` multiplies the dynamics defect that defines `x_k`.
    pub(crate) lam: Vec<SVector<f64, NX>>,
    pub(crate) zl_x: Vec<SVector<f64, NX>>,
    pub(crate) zu_x: Vec<SVector<f64, NX>>,
    pub(crate) zl_u: Vec<SVector<f64, NU>>,
    pub(crate) zu_u: Vec<SVector<f64, NU>>,
    /// Path-constraint slacks and multipliers, `num_path` per stage.
    pub(crate) s: Vec<f64>,
    pub(crate) z: Vec<f64>,
    /// Elastic slacks of the path constraints (zero for hard constraints).
    pub(crate) e: Vec<f64>,
    /// Whether the duals hold a previous solve's values (a warm start).
    pub(crate) has_duals: bool,
}

impl<const NX: usize, const NU: usize> Clone for Iterate<NX, NU> {
    fn clone(&self) -> Self {
        let mut copy = Self::new(0, 0);
        copy.clone_from(self);
        copy
    }

    /// Copies into the existing storage: no allocation once the capacities match, so a
    /// controller can keep a backup plan every step for free.
    fn clone_from(&mut self, source: &Self) {
        self.horizon = source.horizon;
        self.num_path = source.num_path;
        self.x.clone_from(&source.x);
        self.u.clone_from(&source.u);
        self.lam.clone_from(&source.lam);
        self.zl_x.clone_from(&source.zl_x);
        self.zu_x.clone_from(&source.zu_x);
        self.zl_u.clone_from(&source.zl_u);
        self.zu_u.clone_from(&source.zu_u);
        self.s.clone_from(&source.s);
        self.z.clone_from(&source.z);
        self.e.clone_from(&source.e);
        self.has_duals = source.has_duals;
    }
}

impl<const NX: usize, const NU: usize> Iterate<NX, NU> {
    pub(crate) fn new(capacity: usize, num_path: usize) -> Self {
        let n = capacity + 1;
        Self {
            horizon: capacity,
            num_path,
            x: vec![SVector::zeros(); n],
            u: vec![SVector::zeros(); capacity.max(1)],
            lam: vec![SVector::zeros(); n],
            zl_x: vec![SVector::zeros(); n],
            zu_x: vec![SVector::zeros(); n],
            zl_u: vec![SVector::zeros(); capacity.max(1)],
            zu_u: vec![SVector::zeros(); capacity.max(1)],
            s: vec![0.0; n * num_path],
            z: vec![0.0; n * num_path],
            e: vec![0.0; n * num_path],
            has_duals: false,
        }
    }

    /// The horizon of the last problem set or solved.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// State `x_k`, `k = 0..=N`.
    pub fn state(&self, k: usize) -> [f64; NX] {
        self.x[k].into()
    }

    /// Control `u_k`, `k < N`.
    pub fn control(&self, k: usize) -> [f64; NU] {
        self.u[k].into()
    }

    /// All states `x_0..=x_N`.
    pub fn states(&self) -> impl Iterator<Item = [f64; NX]> + '_ {
        self.x[..=self.horizon].iter().map(|v| (*v).into())
    }

    /// All controls `u_0..u_{N-1}`.
    pub fn controls(&self) -> impl Iterator<Item = [f64; NU]> + '_ {
        self.u[..self.horizon].iter().map(|v| (*v).into())
    }

    /// The costate `lambda_k` (multiplier of the dynamics defect that defines `x_k`; for
    /// `k = 0` and a fixed first state, of the initial-state constraint).
    pub fn costate(&self, k: usize) -> [f64; NX] {
        self.lam[k].into()
    }

    /// Multipliers of the path constraints at stage `k`.
    pub fn path_multipliers(&self, k: usize) -> &[f64] {
        &self.z[k * self.num_path..(k + 1) * self.num_path]
    }

    /// Overwrites state `x_k` (a primal initial guess).
    pub fn set_state(&mut self, k: usize, x: [f64; NX]) {
        self.x[k] = x.into();
    }

    /// Overwrites control `u_k` (a primal initial guess).
    pub fn set_control(&mut self, k: usize, u: [f64; NU]) {
        self.u[k] = u.into();
    }

    /// Forgets the duals, so the next solve is a cold start from the current primal guess.
    pub fn forget_duals(&mut self) {
        self.has_duals = false;
    }

    /// Whether the next solve is warm-started with duals of a previous one.
    pub fn has_duals(&self) -> bool {
        self.has_duals
    }

    /// Shifts the whole primal-dual point one stage earlier, repeating the last stage: the
    /// receding-horizon warm start. The new last control is `last_control`, or a repeat of
    /// the previous last control when `None`.
    pub fn shift(&mut self, last_control: Option<[f64; NU]>) {
        let n = self.horizon;
        if n == 0 {
            return;
        }
        self.x.copy_within(1..=n, 0);
        self.lam.copy_within(1..=n, 0);
        self.zl_x.copy_within(1..=n, 0);
        self.zu_x.copy_within(1..=n, 0);
        self.u.copy_within(1..n, 0);
        self.zl_u.copy_within(1..n, 0);
        self.zu_u.copy_within(1..n, 0);
        if let Some(u) = last_control {
            self.u[n - 1] = u.into();
        }
        let m = self.num_path;
        if m > 0 {
            self.s.copy_within(m..(n + 1) * m, 0);
            self.z.copy_within(m..(n + 1) * m, 0);
            self.e.copy_within(m..(n + 1) * m, 0);
        }
    }

    /// Sets the horizon (at most the capacity), extending by repeating the last stage or
    /// truncating.
    pub(crate) fn set_horizon(&mut self, horizon: usize) {
        let horizon = horizon.min(self.x.len() - 1);
        if horizon > self.horizon {
            self.resize(horizon);
        } else {
            self.horizon = horizon;
        }
    }

    /// Extends the horizon in place (for a growing estimation window) by repeating the
    /// last stage. Capacity must allow it.
    pub(crate) fn resize(&mut self, horizon: usize) {
        let old = self.horizon;
        for k in (old + 1)..=horizon {
            self.x[k] = self.x[old];
            self.lam[k] = self.lam[old];
            self.zl_x[k] = self.zl_x[old];
            self.zu_x[k] = self.zu_x[old];
            if k >= 1 && old >= 1 {
                self.u[k - 1] = self.u[old - 1];
                self.zl_u[k - 1] = self.zl_u[old - 1];
                self.zu_u[k - 1] = self.zu_u[old - 1];
            }
            let m = self.num_path;
            for i in 0..m {
                self.s[k * m + i] = self.s[old * m + i];
                self.z[k * m + i] = self.z[old * m + i];
                self.e[k * m + i] = self.e[old * m + i];
            }
        }
        self.horizon = horizon;
    }
}
