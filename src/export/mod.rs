//! Files a robot stack can take: the path (JSON, and YAML shaped like nav_msgs/Path),
//! the forbidden space as a Nav2 keepout filter mask (PGM + map YAML), and the point
//! clouds (PCD and PLY).

pub mod plot;
mod run;

pub use run::{
    color_of, figure_for, path_line, plot_run, static_cloud, write_outputs,
    STATIC_POINTS_PER_OBJECT,
};

use std::fmt::Write as _;
use std::path::Path;

use stpr_planner::geometry::{Aabb, Point};

pub fn path_json(path: &[[f64; 3]], length: Option<f64>) -> String {
    serde_json::to_string_pretty(
        &serde_json::json!({"frame_id": "map", "length": length, "poses": path}),
    )
    .unwrap()
        + "\n"
}

/// nav_msgs/Path as YAML: each pose faces the next point (yaw only).
pub fn path_yaml(path: &[[f64; 3]]) -> String {
    let mut s = String::from("header:\n  frame_id: map\nposes:\n");
    for (i, p) in path.iter().enumerate() {
        let next = path
            .get(i + 1)
            .or(if i > 0 { path.get(i - 1) } else { None });
        let yaw = match next {
            Some(n) if i + 1 < path.len() => (n[1] - p[1]).atan2(n[0] - p[0]),
            Some(prev) => (p[1] - prev[1]).atan2(p[0] - prev[0]),
            None => 0.0,
        };
        let _ = write!(
            s,
            "  - header:\n      frame_id: map\n    pose:\n      position: {{x: {:.4}, y: {:.4}, z: {:.4}}}\n      orientation: {{x: 0.0, y: 0.0, z: {:.6}, w: {:.6}}}\n",
            p[0],
            p[1],
            p[2],
            (yaw / 2.0).sin(),
            (yaw / 2.0).cos()
        );
    }
    s
}

/// A keepout mask: one byte per cell, row 0 at the top (max y), 0 = keepout, 254 = free.
pub struct Mask {
    pub width: usize,
    pub height: usize,
    pub resolution: f64,
    pub origin: [f64; 2],
    pub cells: Vec<u8>,
}

impl Mask {
    /// Cells whose centre `forbidden` says is forbidden are keepout.
    pub fn build(
        bounds: &Aabb,
        resolution: f64,
        z: f64,
        forbidden: &mut dyn FnMut(&[Point]) -> Vec<bool>,
    ) -> Mask {
        let width = ((bounds.max.x - bounds.min.x) / resolution).ceil() as usize;
        let height = ((bounds.max.y - bounds.min.y) / resolution).ceil() as usize;
        let mut centres = Vec::with_capacity(width * height);
        for row in 0..height {
            let y = bounds.min.y + (height - 1 - row) as f64 * resolution + resolution / 2.0;
            for col in 0..width {
                centres.push(Point::new(
                    bounds.min.x + col as f64 * resolution + resolution / 2.0,
                    y,
                    z,
                ));
            }
        }
        let f = forbidden(&centres);
        Mask {
            width,
            height,
            resolution,
            origin: [bounds.min.x, bounds.min.y],
            cells: f.iter().map(|&b| if b { 0 } else { 254 }).collect(),
        }
    }

    pub fn write(&self, pgm: &Path) -> std::io::Result<()> {
        let mut bytes = format!(
            "P5\n# stpr keepout mask\n{} {}\n255\n",
            self.width, self.height
        )
        .into_bytes();
        bytes.extend_from_slice(&self.cells);
        std::fs::write(pgm, bytes)?;
        let name = pgm
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("keepout.pgm");
        let yaml = format!(
            "image: {name}\nmode: trinary\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
            self.resolution, self.origin[0], self.origin[1]
        );
        std::fs::write(pgm.with_extension("yaml"), yaml)
    }
}

pub fn pcd(points: &[Point]) -> String {
    let mut s = format!(
        "# .PCD v0.7 - written by stpr\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n",
        n = points.len()
    );
    for p in points {
        let _ = writeln!(s, "{:.5} {:.5} {:.5}", p.x, p.y, p.z);
    }
    s
}

pub fn ply(points: &[Point]) -> String {
    let mut s = format!("ply\nformat ascii 1.0\ncomment written by stpr\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n", points.len());
    for p in points {
        let _ = writeln!(s, "{:.5} {:.5} {:.5}", p.x, p.y, p.z);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_poses_face_the_next_point() {
        let y = path_yaml(&[[0.0, 0.0, 0.1], [0.0, 1.0, 0.1]]);
        // yaw 90 degrees: z = sin(45), w = cos(45).
        assert!(
            y.contains("orientation: {x: 0.0, y: 0.0, z: 0.707107, w: 0.707107}"),
            "{y}"
        );
        assert_eq!(y.matches("- header:").count(), 2);
    }

    #[test]
    fn masks_mark_forbidden_cells_with_the_top_row_first() {
        let b = Aabb::from_bounds([0.0, 2.0, 0.0, 1.0, 0.0, 0.0]);
        let m = Mask::build(&b, 0.5, 0.1, &mut |pts: &[Point]| {
            pts.iter().map(|p| p.y > 0.5 && p.x < 0.5).collect()
        });
        assert_eq!((m.width, m.height), (4, 2));
        assert_eq!(m.cells, vec![0, 254, 254, 254, 254, 254, 254, 254]);
        let dir = tempfile::tempdir().unwrap();
        m.write(&dir.path().join("k.pgm")).unwrap();
        let pgm = std::fs::read(dir.path().join("k.pgm")).unwrap();
        assert!(pgm.starts_with(b"P5\n") && pgm.len() > 8);
        let yaml = std::fs::read_to_string(dir.path().join("k.yaml")).unwrap();
        assert!(
            yaml.contains("image: k.pgm")
                && yaml.contains("origin: [0, 0, 0.0]")
                && yaml.contains("mode: trinary")
        );
    }

    #[test]
    fn point_cloud_headers_count_the_points() {
        let pts = vec![Point::new(1.0, 2.0, 3.0); 3];
        assert!(
            pcd(&pts).contains("WIDTH 3\nHEIGHT 1")
                && pcd(&pts).contains("POINTS 3\nDATA ascii\n1.00000 2.00000 3.00000")
        );
        assert!(
            ply(&pts).contains("element vertex 3")
                && ply(&pts).ends_with("1.00000 2.00000 3.00000\n")
        );
    }
}
