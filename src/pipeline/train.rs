//! `train`: learn each logged axis's friction from a sensor log.
