//! fbswarm: trajectory planning for free-floating space robots with swarm optimizers.
pub mod error;
