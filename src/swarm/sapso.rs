//! Simulated-annealing PSO: constriction PSO (c1 = c2 = 2.05, χ ≈ 0.7298) whose social guide
//! is a pbest drawn by roulette with weights exp(−(f(P_i) − f(G))/T), T0 = −f(G)/ln 0.2,
//! T ← l·T after each iteration (l = 0.5, eq 34).
//!
//! Each particle draws its own guide. The weights are at most 1 (f(P_i) >= f(G)), so they
//! cannot overflow; when T is 0, negative or not finite (f(G) = 0, say) the roulette
//! degenerates to the gbest itself.
use rand::Rng;

use super::pso::{clamp_velocity, initial_velocity};
use super::{non_negative, positive, unit_open, State, SwarmRng, Update};
use crate::error::{Error, Result};

/// SAPSO parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct SapsoOptions {
    pub c1: f64,
    pub c2: f64,
    /// Annealing constant l in (0, 1).
    pub l: f64,
    /// Velocity clamp as a fraction of each box side; `None` disables it.
    pub vmax: Option<f64>,
}

impl Default for SapsoOptions {
    fn default() -> Self {
        SapsoOptions {
            c1: 2.05,
            c2: 2.05,
            l: 0.5,
            vmax: Some(0.2),
        }
    }
}

impl SapsoOptions {
    pub(crate) fn validate(&self) -> Result<()> {
        non_negative("options.c1", self.c1)?;
        non_negative("options.c2", self.c2)?;
        if self.c1 + self.c2 <= 4.0 {
            return Err(Error::invalid(
                "options.c1",
                format!(
                    "constriction needs c1 + c2 > 4, got {} + {}",
                    self.c1, self.c2
                ),
            ));
        }
        unit_open("options.l", self.l)?;
        if let Some(v) = self.vmax {
            positive("options.vmax", v)?;
        }
        Ok(())
    }
}

/// Clerc's constriction factor χ = 2 / |2 − φ − √(φ² − 4φ)|, φ = c1 + c2 > 4.
pub fn constriction(c1: f64, c2: f64) -> f64 {
    let phi = c1 + c2;
    2.0 / (2.0 - phi - (phi * phi - 4.0 * phi).sqrt()).abs()
}

/// The annealing temperature: T_k = T0 · l^k with T0 = −f(G0)/ln 0.2, where G0 is the
/// gbest after the initial evaluation and k the number of completed iterations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Temperature {
    pub t0: f64,
    pub l: f64,
}

impl Temperature {
    pub fn new(f_gbest: f64, l: f64) -> Temperature {
        Temperature {
            t0: -f_gbest / 0.2f64.ln(),
            l,
        }
    }
    /// Temperature used in iteration k + 1 (after k completed iterations).
    pub fn at(&self, k: usize) -> f64 {
        self.t0 * self.l.powi(k as i32)
    }
}

pub(crate) struct Sapso {
    o: SapsoOptions,
    chi: f64,
    v: Vec<f64>,
    temp: f64,
    weights: Vec<f64>,
}

impl Sapso {
    pub(crate) fn new(o: SapsoOptions, _m: usize, _d: usize) -> Sapso {
        let chi = constriction(o.c1, o.c2);
        Sapso {
            o,
            chi,
            v: Vec::new(),
            temp: 0.0,
            weights: Vec::new(),
        }
    }

    /// Roulette over the pbests: returns a particle index.
    fn draw_guide(&self, s: &State, total: f64, rng: &mut SwarmRng) -> usize {
        let r: f64 = rng.random();
        if !(total > 0.0 && total.is_finite()) {
            return s.g;
        }
        let mut acc = 0.0;
        let target = r * total;
        for (i, w) in self.weights.iter().enumerate() {
            acc += w;
            if target < acc {
                return i;
            }
        }
        s.g
    }
}

impl Update for Sapso {
    fn start(&mut self, s: &State, rng: &mut SwarmRng) {
        self.v = initial_velocity(s, self.o.vmax, rng);
        self.temp = Temperature::new(s.fgbest(), self.o.l).t0;
    }

    fn propose(&mut self, s: &mut State, _t: usize, _maxiter: usize, rng: &mut SwarmRng) {
        let (m, d) = (s.m, s.d);
        let fg = s.fgbest();
        let usable = self.temp > 0.0 && self.temp.is_finite() && fg.is_finite();
        self.weights.clear();
        self.weights
            .extend(s.fpbest.iter().enumerate().map(|(i, &f)| {
                if usable {
                    // f >= fg; an infinite f gets weight 0.
                    (-(f - fg) / self.temp).exp()
                } else if i == s.g {
                    1.0
                } else {
                    0.0
                }
            }));
        let total: f64 = self.weights.iter().sum();
        for i in 0..m {
            let guide = self.draw_guide(s, total, rng) * d;
            for j in 0..d {
                let k = i * d + j;
                let r1: f64 = rng.random();
                let r2: f64 = rng.random();
                let x = s.x[k];
                let v = self.chi
                    * (self.v[k]
                        + self.o.c1 * r1 * (s.pbest[k] - x)
                        + self.o.c2 * r2 * (s.pbest[guide + j] - x));
                let v = clamp_velocity(v, self.o.vmax, s.lo[j], s.hi[j]);
                self.v[k] = v;
                s.x[k] = x + v;
            }
        }
        self.temp *= self.o.l;
    }

    fn temperature(&self) -> Option<f64> {
        Some(self.temp)
    }
}
