//! Worlds: the static obstacles, read from Gazebo SDF files.

mod collada;
mod sdf;

pub use collada::mesh_bounds;
pub use sdf::{load_world, Collision, ModelPath, World, WorldError};
