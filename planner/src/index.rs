//! Nearest-obstacle queries over point clouds: "is any point within r of here?".
//!
//! Two implementations behind one trait: a kiddo kd-tree (the paper's design) and a
//! uniform hash grid. `stpr bench planner` measures both; the grid is the default
//! because it answered the planners' query several times faster (README table).

use std::collections::HashMap;

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use crate::geometry::Point;

/// The index the planners use unless told otherwise: the grid, with cells the size of
/// the query radius (the faster of the two in `stpr bench planner`).
pub fn default_index(points: &[Point], query_radius: f64) -> Box<dyn ObstacleIndex> {
    Box::new(GridIndex::new(points, query_radius.max(0.01)))
}

/// Point clouds the checker asks "is any point within r of here?"; swap implementations freely.
pub trait ObstacleIndex: Send + Sync {
    /// Is any stored point strictly closer than `r` to `p`?
    fn any_within(&self, p: &Point, r: f64) -> bool;
    /// Distance to the nearest stored point (`None` when empty).
    fn nearest_distance(&self, p: &Point) -> Option<f64>;
    /// Number of stored points.
    fn len(&self) -> usize;
    /// The stored points (the checker flattens them for a cylindrical body).
    fn points(&self) -> Vec<Point>;
    /// No points stored.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// kiddo's immutable kd-tree (the mutable one has panicked on many equal coordinates,
/// which lattice clouds have; the immutable one is built once and handles them).
pub struct KdIndex {
    tree: Option<ImmutableKdTree<f64, 3>>,
    points: Vec<Point>,
}

impl KdIndex {
    /// Builds the tree once (it cannot grow).
    pub fn new(points: &[Point]) -> KdIndex {
        let raw: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        KdIndex {
            tree: (!raw.is_empty()).then(|| ImmutableKdTree::new_from_slice(&raw)),
            points: points.to_vec(),
        }
    }
}

impl ObstacleIndex for KdIndex {
    fn any_within(&self, p: &Point, r: f64) -> bool {
        self.nearest_distance(p).is_some_and(|d| d < r)
    }
    fn nearest_distance(&self, p: &Point) -> Option<f64> {
        let t = self.tree.as_ref()?;
        Some(
            t.nearest_one::<SquaredEuclidean>(&[p.x, p.y, p.z])
                .distance
                .sqrt(),
        )
    }
    fn len(&self) -> usize {
        self.points.len()
    }
    fn points(&self) -> Vec<Point> {
        self.points.clone()
    }
}

/// Points bucketed in cubic cells; a query looks only at the cells within reach.
pub struct GridIndex {
    cell: f64,
    cells: HashMap<(i32, i32, i32), Vec<Point>>,
    n: usize,
}

impl GridIndex {
    /// `cell` is best about the query radius.
    pub fn new(points: &[Point], cell: f64) -> GridIndex {
        assert!(cell > 0.0, "grid cell size must be positive");
        let mut cells: HashMap<(i32, i32, i32), Vec<Point>> = HashMap::new();
        for p in points {
            cells.entry(Self::key(cell, p)).or_default().push(*p);
        }
        GridIndex {
            cell,
            cells,
            n: points.len(),
        }
    }

    fn key(cell: f64, p: &Point) -> (i32, i32, i32) {
        (
            (p.x / cell).floor() as i32,
            (p.y / cell).floor() as i32,
            (p.z / cell).floor() as i32,
        )
    }
}

impl ObstacleIndex for GridIndex {
    fn any_within(&self, p: &Point, r: f64) -> bool {
        let reach = (r / self.cell).ceil() as i32;
        let (cx, cy, cz) = Self::key(self.cell, p);
        let r2 = r * r;
        for dx in -reach..=reach {
            for dy in -reach..=reach {
                for dz in -reach..=reach {
                    if let Some(pts) = self.cells.get(&(cx + dx, cy + dy, cz + dz)) {
                        if pts.iter().any(|q| (q - p).norm_squared() < r2) {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }

    fn nearest_distance(&self, p: &Point) -> Option<f64> {
        if self.n == 0 {
            return None;
        }
        // Grow the search shell until a hit, then one more shell (a nearer point can
        // sit in the next ring's corner).
        let (cx, cy, cz) = Self::key(self.cell, p);
        let mut best = f64::INFINITY;
        let mut ring = 0i32;
        loop {
            for dx in -ring..=ring {
                for dy in -ring..=ring {
                    for dz in -ring..=ring {
                        if dx.abs().max(dy.abs()).max(dz.abs()) != ring {
                            continue;
                        }
                        if let Some(pts) = self.cells.get(&(cx + dx, cy + dy, cz + dz)) {
                            for q in pts {
                                best = best.min((q - p).norm());
                            }
                        }
                    }
                }
            }
            // Everything beyond ring r is at least r * cell away.
            if best <= ring as f64 * self.cell || ring > 1 << 14 {
                return Some(best);
            }
            ring += 1;
        }
    }

    fn len(&self) -> usize {
        self.n
    }

    fn points(&self) -> Vec<Point> {
        self.cells.values().flatten().copied().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Aabb;
    use crate::sampling::{rng, uniform_in_box};

    #[test]
    fn kd_and_grid_agree_with_brute_force() {
        let b = Aabb::from_bounds([-3.0, 3.0, -2.0, 2.0, 0.0, 1.0]);
        let mut r = rng(9);
        let mut pts = uniform_in_box(&b, 3000, &mut r);
        // Many equal coordinates, as lattices have.
        pts.extend(std::iter::repeat_n(Point::new(0.5, 0.5, 0.5), 500));
        let kd = KdIndex::new(&pts);
        let grid = GridIndex::new(&pts, 0.2);
        for q in uniform_in_box(&b.inflate(1.0), 500, &mut r) {
            let brute = pts
                .iter()
                .map(|p| (p - q).norm())
                .fold(f64::INFINITY, f64::min);
            assert!((kd.nearest_distance(&q).unwrap() - brute).abs() < 1e-9);
            assert!((grid.nearest_distance(&q).unwrap() - brute).abs() < 1e-9);
            for rad in [0.05, 0.2, 0.37] {
                assert_eq!(kd.any_within(&q, rad), brute < rad);
                assert_eq!(grid.any_within(&q, rad), brute < rad);
            }
        }
        assert!(KdIndex::new(&[])
            .nearest_distance(&Point::origin())
            .is_none());
        assert!(!GridIndex::new(&[], 0.1).any_within(&Point::origin(), 5.0));
    }
}
