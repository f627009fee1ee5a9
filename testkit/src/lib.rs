//! stpr's test kit: what the tests of every workspace (the root one and lower/) share.
//! Dev-only: no product crate depends on it outside `[dev-dependencies]`.

pub mod aws;
pub mod corpus;
pub mod edge;
pub mod points;
pub mod python;
pub mod rng;
pub mod shared;
