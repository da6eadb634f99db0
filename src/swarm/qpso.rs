//! Quantum-behaved PSO (Sun et al.; eq 31–32) and the paper's IQPSO, which only changes the
//! contraction–expansion coefficient λ to the schedule of eq 33.
//!
//! Per iteration: mbest C = mean of the pbests; for each particle i and coordinate j, in this
//! order, φ ~ U(0,1), u = 1 − U(0,1) ∈ (0, 1] and a sign draw;
//! p = φ P_ij + (1 − φ) G_j (eq 31), x = p ± λ |C_j − x_ij| ln(1/u) (eq 32).
use rand::Rng;

use super::{positive, unit_open, State, SwarmRng, Update};
use crate::error::{Error, Result};

/// The shape of λ(t) over the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Schedule {
    /// Linear from a to b (classic QPSO).
    Linear,
    /// Eq 33 exactly as printed (and as in the paper's Figure 4 code): it jumps at t = wN,
    /// from a − (a−b)w² to b + (a−b)(1−w)² (0.875 → 0.625 for w = 0.5).
    #[default]
    Paper,
    /// Eq 33 with denominators w²N³ and (1−w)²N³, which makes λ continuous at t = wN.
    Continuous,
}

impl Schedule {
    pub fn from_name(name: &str) -> Result<Schedule> {
        match name {
            "linear" => Ok(Schedule::Linear),
            "paper" => Ok(Schedule::Paper),
            "continuous" => Ok(Schedule::Continuous),
            other => Err(Error::invalid(
                "options.schedule",
                format!(
                    "unknown schedule {other:?}; expected \"paper\", \"continuous\" or \"linear\""
                ),
            )),
        }
    }
}

/// λ at iteration t of N (eq 33 for `Paper` and `Continuous`; `w` is ignored by `Linear`).
/// λ(0) = a and λ(N) = b for every schedule.
pub fn lambda(schedule: Schedule, t: f64, n: f64, w: f64, a: f64, b: f64) -> f64 {
    match schedule {
        Schedule::Linear => a - (a - b) * t / n,
        Schedule::Paper | Schedule::Continuous => {
            let (p1, p2) = match schedule {
                Schedule::Paper => (w, 1.0 - w),
                _ => (w * w, (1.0 - w) * (1.0 - w)),
            };
            let n3 = n * n * n;
            if t <= w * n {
                a - (a - b) * t * t * t / (p1 * n3)
            } else {
                let r = n - t;
                b + (a - b) * r * r * r / (p2 * n3)
            }
        }
    }
}

/// QPSO parameters: λ goes linearly from a to b.
#[derive(Clone, Debug, PartialEq)]
pub struct QpsoOptions {
    pub a: f64,
    pub b: f64,
}

impl Default for QpsoOptions {
    fn default() -> Self {
        QpsoOptions { a: 1.0, b: 0.5 }
    }
}

impl QpsoOptions {
    pub(crate) fn validate(&self) -> Result<()> {
        positive("options.a", self.a)?;
        positive("options.b", self.b)
    }
}

/// IQPSO parameters (eq 33–35): a = 1, b = 0.5, w = 0.1 for the test functions (eq 34; the
/// planner uses 0.5, eq 35).
#[derive(Clone, Debug, PartialEq)]
pub struct IqpsoOptions {
    pub a: f64,
    pub b: f64,
    pub w: f64,
    pub schedule: Schedule,
}

impl Default for IqpsoOptions {
    fn default() -> Self {
        IqpsoOptions {
            a: 1.0,
            b: 0.5,
            w: 0.1,
            schedule: Schedule::Paper,
        }
    }
}

impl IqpsoOptions {
    pub(crate) fn validate(&self) -> Result<()> {
        positive("options.a", self.a)?;
        positive("options.b", self.b)?;
        unit_open("options.w", self.w)
    }
}

pub(crate) struct Qpso {
    a: f64,
    b: f64,
    /// IQPSO's (w, schedule); `None` is QPSO's linear λ.
    iq: Option<(f64, Schedule)>,
    mbest: Vec<f64>,
}

impl Qpso {
    pub(crate) fn new(a: f64, b: f64, iq: Option<(f64, Schedule)>) -> Qpso {
        Qpso {
            a,
            b,
            iq,
            mbest: Vec::new(),
        }
    }
}

impl Update for Qpso {
    fn propose(&mut self, s: &mut State, t: usize, maxiter: usize, rng: &mut SwarmRng) {
        let (w, schedule) = self.iq.unwrap_or((0.5, Schedule::Linear));
        let lam = lambda(schedule, t as f64, maxiter as f64, w, self.a, self.b);
        let (m, d) = (s.m, s.d);
        // C_j = (1/M) Σ_i P_ij
        self.mbest.clear();
        self.mbest.resize(d, 0.0);
        for i in 0..m {
            for (c, p) in self.mbest.iter_mut().zip(&s.pbest[i * d..(i + 1) * d]) {
                *c += p;
            }
        }
        for c in self.mbest.iter_mut() {
            *c /= m as f64;
        }
        let g = s.g * d;
        for i in 0..m {
            for j in 0..d {
                let k = i * d + j;
                let phi: f64 = rng.random();
                let u = 1.0 - rng.random::<f64>();
                // The sign draw: U(0,1) < 0.5 is the top bit of the 53 bits behind it, so
                // take that bit and flip the step's sign without a branch.
                let minus = rng.random::<f64>() >= 0.5;
                let p = phi * s.pbest[k] + (1.0 - phi) * s.pbest[g + j];
                // λ |C − x| ln(1/u) = −λ |C − x| ln u >= 0
                let step = -lam * (self.mbest[j] - s.x[k]).abs() * u.ln();
                let step = f64::from_bits(step.to_bits() ^ ((minus as u64) << 63));
                s.x[k] = p + step;
            }
        }
    }
}
