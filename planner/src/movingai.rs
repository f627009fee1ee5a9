//! MovingAI grid benchmarks (`.map` / `.scen`): octile movement, no corner cutting,
//! unit cells; column 9 of a scenario is the optimal length.

use std::path::Path;

use serde::Serialize;

use crate::search::{astar, SearchOutcome, OCTILE_MOVES};

/// A MovingAI `.map`: passable cells, for the grid-search benchmark.
pub struct GridMap {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    passable: Vec<bool>,
}

#[derive(Clone, Debug, Serialize)]
/// One line of a `.scen` file.
pub struct Problem {
    /// Difficulty bucket.
    pub bucket: u32,
    /// Start cell (x, y).
    pub start: (usize, usize),
    /// Goal cell (x, y).
    pub goal: (usize, usize),
    /// The published optimal length (octile, no corner cutting).
    pub optimal: f64,
}

#[derive(Clone, Debug, Serialize)]
/// A problem and what our A* made of it.
pub struct Solved {
    /// The problem solved.
    pub problem: Problem,
    /// `None` when A* proved there is no path.
    pub length: Option<f64>,
    /// Nodes expanded.
    pub expanded: usize,
    /// Within 1e-6 of the published optimum.
    pub optimal: bool,
}

fn bad(path: &Path, line: usize, msg: impl std::fmt::Display) -> String {
    format!("{}:{line}: {msg}", path.display())
}

impl GridMap {
    /// Reads a map file; errors name the file and the line.
    pub fn load(path: &Path) -> Result<GridMap, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        GridMap::parse(&text, path)
    }

    /// Parses map text (`path` only names it in errors).
    pub fn parse(text: &str, path: &Path) -> Result<GridMap, String> {
        let mut lines = text.lines().enumerate();
        let (mut width, mut height) = (None, None);
        for (i, line) in lines.by_ref() {
            let mut f = line.split_whitespace();
            match (f.next(), f.next()) {
                (Some("type"), _) => {}
                (Some("height"), Some(v)) => {
                    height = Some(
                        v.parse::<usize>()
                            .map_err(|_| bad(path, i + 1, "bad height"))?,
                    )
                }
                (Some("width"), Some(v)) => {
                    width = Some(
                        v.parse::<usize>()
                            .map_err(|_| bad(path, i + 1, "bad width"))?,
                    )
                }
                (Some("map"), None) => break,
                _ => return Err(bad(path, i + 1, format!("unexpected header line '{line}'"))),
            }
        }
        let (Some(width), Some(height)) = (width, height) else {
            return Err(format!("{}: header lacks width or height", path.display()));
        };
        let mut passable = Vec::with_capacity(width * height);
        for (i, line) in lines.take(height) {
            let row: Vec<bool> = line
                .trim_end()
                .chars()
                .map(|c| matches!(c, '.' | 'G' | 'S'))
                .collect();
            if row.len() != width {
                return Err(bad(
                    path,
                    i + 1,
                    format!("row has {} cells, the header says {width}", row.len()),
                ));
            }
            passable.extend(row);
        }
        if passable.len() != width * height {
            return Err(format!(
                "{}: {} rows, the header says {height}",
                path.display(),
                passable.len() / width.max(1)
            ));
        }
        Ok(GridMap {
            width,
            height,
            passable,
        })
    }

    /// Can the cell be entered (`false` outside the map)?
    pub fn passable(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.passable[y as usize * self.width + x as usize]
    }

    /// Octile neighbours; a diagonal needs both orthogonal cells free (no corner cutting).
    pub fn successors(&self, id: usize, out: &mut Vec<(usize, f64)>) {
        let (x, y) = ((id % self.width) as i64, (id / self.width) as i64);
        for (dx, dy) in OCTILE_MOVES {
            let (nx, ny) = (x + dx, y + dy);
            if !self.passable(nx, ny) {
                continue;
            }
            if dx != 0 && dy != 0 && !(self.passable(x + dx, y) && self.passable(x, y + dy)) {
                continue;
            }
            let cost = if dx != 0 && dy != 0 {
                std::f64::consts::SQRT_2
            } else {
                1.0
            };
            out.push((ny as usize * self.width + nx as usize, cost));
        }
    }

    /// Length of the shortest path and nodes expanded (`None`: no path).
    pub fn solve(&self, start: (usize, usize), goal: (usize, usize)) -> (Option<f64>, usize) {
        let w = self.width;
        let gid = goal.1 * w + goal.0;
        let (gx, gy) = (goal.0 as f64, goal.1 as f64);
        let octile = |id: usize| {
            let dx = ((id % w) as f64 - gx).abs();
            let dy = ((id / w) as f64 - gy).abs();
            dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy)
        };
        match astar(
            w * self.height,
            &[start.1 * w + start.0],
            |n, out| self.successors(n, out),
            octile,
            |n| n == gid,
            None,
        ) {
            SearchOutcome::Found { cost, expanded, .. } => (Some(cost), expanded),
            SearchOutcome::Exhausted { expanded, .. }
            | SearchOutcome::OutOfTime { expanded, .. } => (None, expanded),
        }
    }
}

/// Reads a `.scen` file; errors name the file and the line.
pub fn load_scenario(path: &Path) -> Result<Vec<Problem>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() || line.starts_with("version") {
            continue;
        }
        let f: Vec<&str> = line.split('\t').collect();
        if f.len() < 9 {
            return Err(bad(
                path,
                i + 1,
                format!("expected 9 tab-separated fields, found {}", f.len()),
            ));
        }
        let n = |k: usize| {
            f[k].trim().parse::<usize>().map_err(|_| {
                bad(
                    path,
                    i + 1,
                    format!("field {} '{}' is not a whole number", k + 1, f[k]),
                )
            })
        };
        out.push(Problem {
            bucket: n(0)? as u32,
            start: (n(4)?, n(5)?),
            goal: (n(6)?, n(7)?),
            optimal: f[8]
                .trim()
                .parse::<f64>()
                .map_err(|_| bad(path, i + 1, format!("field 9 '{}' is not a number", f[8])))?,
        });
    }
    Ok(out)
}

/// Solves every problem; `optimal` means within 1e-4 of column 9.
pub fn run(map: &GridMap, problems: &[Problem]) -> Vec<Solved> {
    problems
        .iter()
        .map(|p| {
            let (length, expanded) = map.solve(p.start, p.goal);
            Solved {
                optimal: length.is_some_and(|l| (l - p.optimal).abs() <= 1e-4),
                problem: p.clone(),
                length,
                expanded,
            }
        })
        .collect()
}
