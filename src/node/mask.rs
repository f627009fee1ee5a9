//! The proved keepout mask: a grid over the plane whose cell is free (0) only when box
//! queries prove that the robot's body, centred anywhere in the cell, keeps clear of
//! every point a predicate forbids (or cannot answer) and of every static shape. Every
//! other cell is keepout (100). The labels are the certified planner's
//! ([`Labeller::label`]); a cell that is neither proved free nor proved blocked is split
//! (up to a depth) and is free when all its parts are.

use std::time::Instant;

use serde::Serialize;
use stpr_planner::cells::{CellLabel, Labeller, Rect};
use stpr_planner::geometry::Aabb;
use stpr_planner::region::Region;
use stpr_planner::statics::Statics;

use crate::InputError;

/// The most cells a mask may have (a 100 m x 100 m map at 5 cm).
pub const MAX_CELLS: usize = 4_000_000;

/// Mask value of a cell proved free.
pub const FREE: i8 = 0;
/// Mask value of every other cell: Nav2's keepout filter makes it lethal.
pub const KEEPOUT: i8 = 100;

/// Smallest box the search for a blocker goes down to, and its budgets (the certified
/// planner's defaults).
const PROBE_MIN: f64 = 1e-4;
const PROBE_BUDGET: usize = 150;
const QUICK_BUDGET: usize = 8;
/// Cells per side of the blocks asked first: a region that allows a block's
/// neighbourhood allows each of its cells'.
const BLOCK: usize = 8;

/// Where the mask lies: cell `(i, j)` is `[x0 + i r, x0 + (i + 1) r] x [y0 + j r, ...]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MaskGrid {
    /// The corner of cell (0, 0): its lowest x and y.
    pub origin: [f64; 2],
    /// Cell side, metres.
    pub resolution: f64,
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
}

impl MaskGrid {
    /// A grid at `resolution` from `origin` (default: the lowest corner of `bounds`)
    /// with `size` cells (default: enough to cover `bounds`). Nonsense is an
    /// [`InputError`].
    pub fn covering(
        bounds: &Aabb,
        resolution: f64,
        origin: Option<[f64; 2]>,
        size: Option<[usize; 2]>,
    ) -> Result<MaskGrid, InputError> {
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(InputError(format!(
                "the mask resolution must be a positive number of metres, got {resolution}"
            )));
        }
        if resolution < 1e-4 {
            return Err(InputError(format!(
                "a mask resolution of {resolution} m is below the 0.1 mm allowed"
            )));
        }
        // The message carries a float32 resolution: prove the cells Nav2 will read.
        let resolution = f64::from(resolution as f32);
        let origin = origin.unwrap_or([bounds.min.x, bounds.min.y]);
        if !origin.iter().all(|v| v.is_finite()) {
            return Err(InputError(format!(
                "the mask origin must be finite, got {origin:?}"
            )));
        }
        let span = |lo: f64, hi: f64| ((hi - lo) / resolution - 1e-9).ceil().max(1.0) as usize;
        let [width, height] =
            size.unwrap_or([span(origin[0], bounds.max.x), span(origin[1], bounds.max.y)]);
        if width == 0 || height == 0 {
            return Err(InputError(format!(
                "the mask needs at least one cell each way, got {width} x {height}"
            )));
        }
        if width.saturating_mul(height) > MAX_CELLS || width > u32::MAX as usize {
            return Err(InputError(format!(
                "a mask of {width} x {height} cells is more than the {MAX_CELLS} allowed (use a coarser --resolution)"
            )));
        }
        Ok(MaskGrid {
            origin,
            resolution,
            width,
            height,
        })
    }

    /// The cell's rectangle.
    pub fn cell(&self, i: usize, j: usize) -> Rect {
        let (x0, y0, r) = (self.origin[0], self.origin[1], self.resolution);
        Rect {
            x0: x0 + i as f64 * r,
            x1: x0 + (i + 1) as f64 * r,
            y0: y0 + j as f64 * r,
            y1: y0 + (j + 1) as f64 * r,
        }
    }

    /// How many cells.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// Never: a grid has a cell at least.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A mask and what was proved about it.
#[derive(Clone, Debug)]
pub struct ProvedMask {
    /// Its grid.
    pub grid: MaskGrid,
    /// Row-major from the origin, x fastest: [`FREE`] or [`KEEPOUT`].
    pub data: Vec<i8>,
    /// Cells proved free.
    pub free: usize,
    /// Cells proved blocked: the body centred anywhere in them meets something.
    pub blocked: usize,
    /// The rest: neither proved (keepout all the same).
    pub undecided: usize,
    /// Box queries asked of the regions.
    pub box_queries: usize,
    /// Seconds spent.
    pub seconds: f64,
}

/// Proves every cell of `grid` against the regions and the static shapes (prepared for
/// the body and planning height), splitting undecided cells `split_depth` times.
pub fn prove_mask(
    grid: &MaskGrid,
    statics: &Statics,
    regions: &mut [&mut dyn Region],
    split_depth: u32,
) -> ProvedMask {
    let t = Instant::now();
    let mut lab = Labeller::new(regions, statics, PROBE_MIN, PROBE_BUDGET, QUICK_BUDGET);
    let (w, h) = (grid.width, grid.height);
    let rects: Vec<Rect> = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .map(|(i, j)| grid.cell(i, j))
        .collect();
    let (bw, bh) = (w.div_ceil(BLOCK), h.div_ceil(BLOCK));
    let blocks: Vec<Rect> = (0..bh)
        .flat_map(|j| (0..bw).map(move |i| (i, j)))
        .map(|(i, j)| {
            let lo = grid.cell(i * BLOCK, j * BLOCK);
            let hi = grid.cell(((i + 1) * BLOCK).min(w) - 1, ((j + 1) * BLOCK).min(h) - 1);
            Rect {
                x0: lo.x0,
                x1: hi.x1,
                y0: lo.y0,
                y1: hi.y1,
            }
        })
        .collect();
    let block_masks = lab.allowed_masks(&blocks);
    let inherited: Vec<u64> = (0..w * h)
        .map(|k| block_masks[(k / w / BLOCK) * bw + (k % w) / BLOCK])
        .collect();
    let labels = lab.label(&rects, &inherited);
    let top: Vec<CellLabel> = labels.iter().map(|l| l.0).collect();

    // Undecided cells, split: `open[c]` counts the parts of cell c not yet proved free,
    // `dead[c]` says a part was proved blocked (the cell cannot be free).
    let mut open = vec![0usize; top.len()];
    let mut dead = vec![false; top.len()];
    let mut pending: Vec<(usize, Rect, u64)> = Vec::new();
    for (c, l) in labels.iter().enumerate() {
        if l.0 == CellLabel::Mixed {
            open[c] = 1;
            pending.push((c, rects[c], l.2));
        }
    }
    for _ in 0..split_depth {
        if pending.is_empty() {
            break;
        }
        let parts: Vec<(usize, Rect, u64)> = pending
            .iter()
            .flat_map(|&(c, r, m)| r.split4().into_iter().map(move |q| (c, q, m)))
            .collect();
        let part_rects: Vec<Rect> = parts.iter().map(|p| p.1).collect();
        let part_masks: Vec<u64> = parts.iter().map(|p| p.2).collect();
        let part_labels = lab.label(&part_rects, &part_masks);
        for &(c, _, _) in &pending {
            open[c] -= 1;
        }
        let mut next = Vec::new();
        for ((c, r, _), (label, _, mask)) in parts.into_iter().zip(part_labels) {
            match label {
                CellLabel::Free => {}
                CellLabel::Blocked => dead[c] = true,
                CellLabel::Mixed => {
                    open[c] += 1;
                    next.push((c, r, mask));
                }
            }
        }
        next.retain(|p| !dead[p.0]);
        pending = next;
    }

    let mut out = ProvedMask {
        grid: *grid,
        data: vec![KEEPOUT; top.len()],
        free: 0,
        blocked: 0,
        undecided: 0,
        box_queries: 0,
        seconds: 0.0,
    };
    for (c, l) in top.iter().enumerate() {
        match l {
            CellLabel::Free => {
                out.data[c] = FREE;
                out.free += 1;
            }
            CellLabel::Blocked => out.blocked += 1,
            CellLabel::Mixed if !dead[c] && open[c] == 0 => {
                out.data[c] = FREE;
                out.free += 1;
            }
            CellLabel::Mixed => out.undecided += 1,
        }
    }
    out.box_queries = lab.box_queries;
    out.seconds = t.elapsed().as_secs_f64();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use stpr_planner::body::Body;
    use stpr_planner::geometry::Point;
    use stpr_planner::region::{BoxVerdict, FnBoxRegion};

    /// A forbidden disk of radius `rho` round `(cx, cy)` at every height, with its exact
    /// box test.
    fn disk(cx: f64, cy: f64, rho: f64) -> impl Region {
        FnBoxRegion {
            name: "disk".into(),
            bbox: None,
            f: move |p: &Point| (p.x - cx).hypot(p.y - cy) <= rho,
            g: move |q: &Aabb| {
                let s = Rect::footprint(q);
                let far = s
                    .corners()
                    .iter()
                    .map(|&(x, y)| (x - cx).hypot(y - cy))
                    .fold(0.0, f64::max);
                if s.distance(cx, cy) > rho {
                    BoxVerdict::Allowed
                } else if far <= rho {
                    BoxVerdict::Forbidden
                } else {
                    BoxVerdict::Unknown
                }
            },
        }
    }

    fn bounds() -> Aabb {
        Aabb::new(Point::new(0.0, 0.0, 0.0), Point::new(2.0, 1.0, 1.0))
    }

    #[test]
    fn the_default_grid_covers_the_bounds() {
        let g = MaskGrid::covering(&bounds(), 0.05, None, None).unwrap();
        assert_eq!((g.width, g.height, g.origin), (40, 20, [0.0, 0.0]));
        let g = MaskGrid::covering(&bounds(), 0.3, Some([-0.5, 0.0]), None).unwrap();
        assert_eq!((g.width, g.height), (9, 4));
        let g = MaskGrid::covering(&bounds(), 0.1, None, Some([3, 2])).unwrap();
        assert_eq!(g.len(), 6);
    }

    #[test]
    fn bad_grids_are_input_errors() {
        for (r, o, s) in [
            (0.0, None, None),
            (f64::NAN, None, None),
            (-1.0, None, None),
            (0.05, Some([f64::INFINITY, 0.0]), None),
            (0.05, None, Some([0, 4])),
            (1e-5, None, None),
        ] {
            let e = MaskGrid::covering(&bounds(), r, o, s).unwrap_err();
            assert!(e.0.contains("mask"), "{e}");
        }
    }

    /// A forbidden disk round (1, 0.5) of radius 0.2: with R = 0.22 a cell is free only
    /// when it keeps more than 0.42 from the centre, and cells within 0.42 of it are
    /// keepout.
    #[test]
    fn a_disk_is_kept_out_with_the_body_radius_and_far_cells_are_free() {
        let (cx, cy, rho, r) = (1.0, 0.5, 0.2, 0.22);
        let mut disk = disk(cx, cy, rho);
        let body = Body::Cylinder {
            radius: r,
            z_min: 0.01,
            z_max: 0.141,
        };
        let statics = Statics::new(&[], body, 0.1);
        let grid = MaskGrid::covering(&bounds(), 0.05, None, None).unwrap();
        let mut regions: Vec<&mut dyn Region> = vec![&mut disk];
        let m = prove_mask(&grid, &statics, &mut regions, 2);
        assert_eq!(m.free + m.blocked + m.undecided, grid.len());
        assert!(m.blocked > 0 && m.free > 0);
        for j in 0..grid.height {
            for i in 0..grid.width {
                let c = grid.cell(i, j);
                let near = c.distance(cx, cy);
                let v = m.data[j * grid.width + i];
                if near <= rho + r {
                    assert_eq!(v, KEEPOUT, "cell {i},{j} reaches the disk");
                }
                if near > rho + r + 0.03 {
                    assert_eq!(v, FREE, "cell {i},{j} is far from the disk");
                }
            }
        }
    }
}
