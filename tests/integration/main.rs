//! The Rust integration tests, one module per area, built as one test binary: one link of the
//! release profile (thin LTO) instead of one per file. Run one area with
//! `cargo test --release --test integration ik::`.

mod common;

mod collision;
mod derivatives;
mod disturbance;
mod dynamics;
mod ik;
mod joint_model;
mod physics;
mod retime;
mod spline;
mod swarm;
mod urdf;
