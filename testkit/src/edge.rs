//! The edge floats point-by-point comparisons include: zeros of both signs, the
//! infinities, NaN, the largest magnitudes, the smallest subnormal and a few exact
//! small values.

/// Every value, in all combinations on the three axes in the corpus comparisons.
pub const EDGES: [f64; 12] = [
    0.0,
    -0.0,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
    1e308,
    -1e308,
    5e-324,
    1.0,
    -1.0,
    0.5,
    2.0,
];

/// All `EDGES.len()^3` combinations, the last axis fastest.
pub fn edge_points() -> Vec<[f64; 3]> {
    let mut pts = Vec::with_capacity(EDGES.len().pow(3));
    for a in EDGES {
        for b in EDGES {
            for c in EDGES {
                pts.push([a, b, c]);
            }
        }
    }
    pts
}
