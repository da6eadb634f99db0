//! fbswarm: plan arm motions of a free-floating space robot that disturb its base least,
//! and search their parameters with swarm optimizers.
//!
//! The Rust core holds the physics (`robot`, `kinematics`, `momentum`, `trajectory`,
//! `rollout`, with `urdf` import) and the optimizers (`swarm`, `functions`). The Python bindings live in
//! `python` behind the `python` cargo feature, so `cargo test` and `cargo bench` need no
//! Python.
pub mod collision;
pub mod config;
pub mod constraints;
pub mod disturbance;
pub mod dynamics;
pub mod error;
pub mod fallback;
pub mod front;
pub mod functions;
pub mod ik;
pub mod kinematics;
pub mod local;
pub mod mesh;
pub mod momentum;
pub mod motion;
pub mod nlp;
pub mod problem;
pub mod quat;
pub mod retime;
pub mod robot;
pub mod rollout;
pub mod sensitivity;
pub mod swarm;
pub mod trajectory;
pub mod urdf;

#[cfg(feature = "python")]
mod python;

pub use error::{Error, Result};
