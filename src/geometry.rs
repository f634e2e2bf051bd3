//! The bottom of the geometry: the vector type every model and evaluator shares.

/// A point or direction in the base frame (f64: the CPU reference; the GPU's f32 mirrors it).
pub type Vec3 = nalgebra::Vector3<f64>;
