//! stpr-planner: the classical half of stpr.
//!
//! It knows nothing of wasm or LLMs. Forbidden space reaches it through the
//! [`region::Region`] trait (classify a batch of points; maybe a bounding box), static
//! obstacles come from SDF worlds as exact shapes, and the planners ask one question of
//! the world: is this state (and this edge) at least the robot radius away from
//! everything forbidden ([`validity::ClearanceChecker`]).
//!
//! [`certified`] answers with proofs instead of samples: regions answer box queries
//! ([`region::Region::classify_boxes`]), cells are proved FREE or BLOCKED
//! ([`cells`]), and the outcome is `found` (a path through FREE cells), `infeasible`
//! (start and goal separated by BLOCKED cells) or `undecided`.

#![warn(missing_docs)]

pub mod astar;
pub mod body;
pub mod cells;
pub mod certified;
mod footprint;
pub mod geometry;
pub mod index;
pub mod movingai;
pub mod region;
pub mod rrtstar;
pub mod sampled_certificate;
pub mod sampling;
pub mod search;
pub mod shape;
pub mod statics;
pub mod status;
pub mod trimesh;
pub mod validity;
pub mod world;
