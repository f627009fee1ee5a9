//! Worlds: the static obstacles, read from Gazebo SDF files and their mesh files.

mod cache;
mod collada;
mod mesh_file;
mod sdf;

pub use cache::{forget_kept_worlds, load_world_cached};
pub use collada::{mesh_bounds, read_collada, RawMesh};
pub use mesh_file::read_mesh;
pub use sdf::{load_world, Collision, ModelPath, World, WorldError};
