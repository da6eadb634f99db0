//! Swarm optimizers.
