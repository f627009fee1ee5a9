//! The points the corpus comparisons run on: every combination of the edge values,
//! then seeded random ones.

use crate::edge::{edge_points, EDGES};
use crate::rng::Rng;

/// Edge points on every axis, then `n` random ones (xorshift64 seeded with `seed | 1`):
/// mostly in [-6, 6], some near the origin, some on a 0.25 grid (exact `<=`
/// boundaries), some mixing in edge values.
pub fn corpus_points(seed: u64, n: usize) -> Vec<[f64; 3]> {
    let mut rng = Rng(seed | 1);
    let mut pts = edge_points();
    pts.reserve(n);
    for _ in 0..n {
        let kind = rng.next_u64() % 10;
        let mut p = [0.0; 3];
        for v in p.iter_mut() {
            *v = match kind {
                0..=5 => rng.unit() * 12.0 - 6.0,
                6 | 7 => rng.unit() * 3.0 - 1.5,
                // On grid lines: hits `<=` boundaries and exact multiples.
                8 => ((rng.unit() * 48.0).floor() - 24.0) * 0.25,
                _ if rng.next_u64().is_multiple_of(3) => {
                    EDGES[(rng.next_u64() % EDGES.len() as u64) as usize]
                }
                _ => rng.unit() * 12.0 - 6.0,
            };
        }
        pts.push(p);
    }
    pts
}

/// The points as the little-endian f64 triples tests/run_python.py reads.
pub fn to_le_bytes(pts: &[[f64; 3]]) -> Vec<u8> {
    pts.iter()
        .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
        .collect()
}
