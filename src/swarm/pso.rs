//! Particle swarm optimisation with inertia weight:
//! v ← w v + c1 r1 (P − x) + c2 r2 (G − x), x ← x + v (eq 34: w = 0.5, c1 = c2 = 2).
//!
//! w = 0.5 with c1 = c2 = 2 lies on the border of the swarm's stability region, so each
//! velocity component is clamped to `vmax` times the width of its box side.
use rand::Rng;

use super::{non_negative, positive, State, SwarmRng, Update};
use crate::error::Result;

/// PSO parameters (eq 34).
#[derive(Clone, Debug, PartialEq)]
pub struct PsoOptions {
    /// Inertia weight.
    pub w: f64,
    /// Cognitive and social acceleration coefficients.
    pub c1: f64,
    pub c2: f64,
    /// Velocity clamp as a fraction of each box side; `None` disables it.
    pub vmax: Option<f64>,
}

impl Default for PsoOptions {
    fn default() -> Self {
        PsoOptions {
            w: 0.5,
            c1: 2.0,
            c2: 2.0,
            vmax: Some(0.2),
        }
    }
}

impl PsoOptions {
    pub(crate) fn validate(&self) -> Result<()> {
        non_negative("options.w", self.w)?;
        non_negative("options.c1", self.c1)?;
        non_negative("options.c2", self.c2)?;
        if let Some(v) = self.vmax {
            positive("options.vmax", v)?;
        }
        Ok(())
    }
}

/// Initial velocities, uniform in ±vmax·(hi − lo) (±(hi − lo) without a clamp), drawn
/// particle by particle, coordinate by coordinate.
pub(crate) fn initial_velocity(s: &State, vmax: Option<f64>, rng: &mut SwarmRng) -> Vec<f64> {
    let frac = vmax.unwrap_or(1.0);
    let mut v = vec![0.0; s.m * s.d];
    for i in 0..s.m {
        for j in 0..s.d {
            let r = frac * (s.hi[j] - s.lo[j]);
            v[i * s.d + j] = r * (2.0 * rng.random::<f64>() - 1.0);
        }
    }
    v
}

/// Clamps a velocity component to ±vmax·(hi − lo).
#[inline]
pub(crate) fn clamp_velocity(v: f64, vmax: Option<f64>, lo: f64, hi: f64) -> f64 {
    match vmax {
        Some(f) => {
            let r = f * (hi - lo);
            v.clamp(-r, r)
        }
        None => v,
    }
}

pub(crate) struct Pso {
    o: PsoOptions,
    v: Vec<f64>,
}

impl Pso {
    pub(crate) fn new(o: PsoOptions, _m: usize, _d: usize) -> Pso {
        Pso { o, v: Vec::new() }
    }
}

impl Update for Pso {
    fn start(&mut self, s: &State, rng: &mut SwarmRng) {
        self.v = initial_velocity(s, self.o.vmax, rng);
    }

    fn propose(&mut self, s: &mut State, _t: usize, _maxiter: usize, rng: &mut SwarmRng) {
        let d = s.d;
        let g = s.g * d;
        for i in 0..s.m {
            for j in 0..d {
                let k = i * d + j;
                let r1: f64 = rng.random();
                let r2: f64 = rng.random();
                let x = s.x[k];
                let v = self.o.w * self.v[k]
                    + self.o.c1 * r1 * (s.pbest[k] - x)
                    + self.o.c2 * r2 * (s.pbest[g + j] - x);
                let v = clamp_velocity(v, self.o.vmax, s.lo[j], s.hi[j]);
                self.v[k] = v;
                s.x[k] = x + v;
            }
        }
    }
}
