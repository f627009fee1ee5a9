//! Where a returned path is accepted: the sampled certificate.
//!
//! A planner sees forbidden space through samples; the certificate asks the regions
//! themselves about the space the robot sweeps. Points at most `R/2` apart along the
//! path, each with a 49-point disk of radius `R`, are handed to every region; any
//! forbidden answer is a real counterexample (a caller can add it to its clouds and
//! plan again). The disks lie where the body is: in the plane of the path for the
//! paper's sphere, and in layers at most `R/2` apart from `z_min` to `z_max` for the
//! upright cylinder.
//!
//! # What it does not prove
//! It is as dense as its samples: a forbidden sliver thinner than the gaps between
//! them (up to about `R/3` across a disk, `R/2` along the path) can escape it. The
//! test `a_sliver_between_samples_escapes` shows a 1 cm sheet that does.

use serde::Serialize;

use crate::body::Body;
use crate::geometry::Point;
use crate::region::Region;

/// A forbidden point found within the robot radius of the path.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Violation {
    /// The region that forbids it.
    pub object: String,
    /// The forbidden point.
    pub point: [f64; 3],
    /// The path sample whose disk it belongs to.
    pub near: [f64; 3],
}

/// What the certificate checked and what it found.
#[derive(Clone, Debug, Serialize)]
pub struct Certificate {
    /// True when no checked point within `R` of the path is forbidden.
    pub ok: bool,
    /// Points asked, summed over the regions.
    pub checked_points: usize,
    /// Path samples are at most this far apart; each is checked with a disk of radius R.
    pub spacing: f64,
    /// Every forbidden point found, in region order.
    pub violations: Vec<Violation>,
}

/// Rings of the robot's disk: (fraction of R, points on the ring). With the centre,
/// 49 points.
const RINGS: [(f64, usize); 3] = [(1.0 / 3.0, 8), (2.0 / 3.0, 16), (1.0, 24)];

/// Points of the disk of radius `r` around `c` in the plane z = c.z.
pub fn disk(c: &Point, r: f64) -> Vec<Point> {
    let mut v = vec![*c];
    for (frac, n) in RINGS {
        for i in 0..n {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            v.push(Point::new(
                c.x + r * frac * a.cos(),
                c.y + r * frac * a.sin(),
                c.z,
            ));
        }
    }
    v
}

/// Samples of the path at most `spacing` apart, both ends included.
pub fn path_samples(path: &[Point], spacing: f64) -> Vec<Point> {
    let mut samples = Vec::new();
    for w in path.windows(2) {
        let n = ((w[1] - w[0]).norm() / spacing).ceil().max(1.0) as usize;
        for i in 0..n {
            samples.push(w[0] + (w[1] - w[0]) * (i as f64 / n as f64));
        }
    }
    if let Some(last) = path.last() {
        samples.push(*last);
    }
    samples
}

fn arr(p: &Point) -> [f64; 3] {
    [p.x, p.y, p.z]
}

/// The heights at which the body's disks are checked over a path sample at `z`.
pub fn layers(body: &Body, z: f64) -> Vec<f64> {
    match *body {
        Body::Sphere { .. } => vec![z],
        Body::Cylinder {
            radius,
            z_min,
            z_max,
        } => {
            let step = (radius / 2.0).max(1e-3);
            let n = ((z_max - z_min) / step).ceil().max(1.0) as usize;
            (0..=n)
                .map(|i| z_min + (z_max - z_min) * i as f64 / n as f64)
                .collect()
        }
    }
}

/// Checks `path` for `body` against every region (see the module documentation for
/// what that does and does not prove).
pub fn certify_path<R: Region>(path: &[Point], regions: &mut [R], body: &Body) -> Certificate {
    let r = body.radius();
    let spacing = r / 2.0;
    let samples = path_samples(path, spacing);
    let mut points = Vec::with_capacity(samples.len() * 49);
    let mut owner = Vec::with_capacity(samples.len() * 49);
    for (i, s) in samples.iter().enumerate() {
        for z in layers(body, s.z) {
            for p in disk(&Point::new(s.x, s.y, z), r) {
                points.push(p);
                owner.push(i);
            }
        }
    }
    let mut violations = Vec::new();
    for reg in regions.iter_mut() {
        let verdicts = reg.classify(&points);
        for (k, forbidden) in verdicts.iter().enumerate() {
            if *forbidden {
                violations.push(Violation {
                    object: reg.name().to_owned(),
                    point: arr(&points[k]),
                    near: arr(&samples[owner[k]]),
                });
            }
        }
    }
    Certificate {
        ok: violations.is_empty(),
        checked_points: points.len() * regions.len(),
        spacing,
        violations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::region::FnRegion;

    const SPHERE: Body = Body::Sphere { radius: 0.2 };

    fn disk_region(cx: f64, cy: f64, radius: f64) -> FnRegion<impl FnMut(&Point) -> bool> {
        FnRegion {
            name: "disk".into(),
            bbox: None,
            f: move |p: &Point| ((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt() < radius,
        }
    }

    fn line(pts: &[(f64, f64)]) -> Vec<Point> {
        pts.iter().map(|&(x, y)| Point::new(x, y, 0.1)).collect()
    }

    #[test]
    fn a_path_past_a_forbidden_disk_fails_with_counterexamples() {
        // A straight line that passes 0.1 m from a disk of radius 0.5; R = 0.2.
        let path = line(&[(-2.0, 0.6), (2.0, 0.6)]);
        let mut regions = [disk_region(0.0, 0.0, 0.5)];
        let c = certify_path(&path, &mut regions, &SPHERE);
        assert!(!c.ok);
        for v in &c.violations {
            assert_eq!(v.object, "disk");
            let d = (v.point[0].powi(2) + v.point[1].powi(2)).sqrt();
            assert!(d < 0.5, "every counterexample is really forbidden: {d}");
            let from_path = (v.point[1] - 0.6).abs();
            assert!(from_path <= 0.2 + 1e-9, "and within R of the path");
        }
    }

    #[test]
    fn a_detour_passes() {
        // The same disk, the path 0.25 m from it: R = 0.2 keeps clear.
        let path = line(&[(-2.0, 0.75), (2.0, 0.75)]);
        let mut regions = [disk_region(0.0, 0.0, 0.5)];
        let c = certify_path(&path, &mut regions, &SPHERE);
        assert!(c.ok, "{:?}", c.violations.first());
        assert_eq!(c.checked_points, path_samples(&path, 0.1).len() * 49);
    }

    #[test]
    fn samples_are_at_most_the_spacing_apart() {
        let path = line(&[(0.0, 0.0), (1.0, 0.0), (1.0, 0.33)]);
        let s = path_samples(&path, 0.1);
        for w in s.windows(2) {
            assert!((w[1] - w[0]).norm() <= 0.1 + 1e-12);
        }
        assert_eq!(s.first(), path.first());
        assert_eq!(s.last(), path.last());
    }

    /// The limit of a sampled certificate, kept as a test so that it stays documented:
    /// a forbidden sheet 1 cm thick across the path, placed between the x offsets of
    /// every certificate point, is not seen.
    #[test]
    fn a_sliver_between_samples_escapes() {
        let path = line(&[(0.0, 0.0), (1.0, 0.0)]);
        // Samples every 0.1 m at x = 0.0, 0.1, ...; the disks' points sit at fixed
        // offsets, and none has x in [0.510, 0.520).
        let all: Vec<f64> = path_samples(&path, 0.1)
            .iter()
            .flat_map(|s| disk(s, 0.2))
            .map(|p| p.x)
            .collect();
        let (lo, hi) = (0.510, 0.520);
        assert!(
            all.iter().all(|x| !(lo..hi).contains(x)),
            "no certificate point falls in the sheet"
        );
        let mut regions = [FnRegion {
            name: "sheet".into(),
            bbox: None,
            f: move |p: &Point| (lo..hi).contains(&p.x),
        }];
        let c = certify_path(&path, &mut regions, &SPHERE);
        assert!(
            c.ok,
            "the sampled certificate passes a path straight through a 1 cm sheet"
        );
    }

    #[test]
    fn the_cylinder_is_checked_over_its_height_band() {
        // A shelf from z = 0.12 to 0.15 over the path: the paper's sphere at the
        // planning height 0.05 checks only its own plane and misses it; the cylinder
        // (0.01 to 0.141) has its top layer inside it.
        let path = line(&[(-1.0, 0.0), (1.0, 0.0)])
            .into_iter()
            .map(|p| Point::new(p.x, p.y, 0.05))
            .collect::<Vec<_>>();
        let shelf = |p: &Point| p.y.abs() < 0.15 && (0.12..0.15).contains(&p.z);
        let mut regions = [FnRegion {
            name: "shelf".into(),
            bbox: None,
            f: shelf,
        }];
        let sphere = certify_path(&path, &mut regions, &Body::Sphere { radius: 0.2 });
        assert!(sphere.ok, "the sphere's disks stay at z = 0.05");
        let cyl = Body::Cylinder {
            radius: 0.2,
            z_min: 0.01,
            z_max: 0.141,
        };
        let hs = layers(&cyl, 0.05);
        assert!(hs.windows(2).all(|w| w[1] - w[0] <= 0.1 + 1e-12));
        assert_eq!((hs[0], *hs.last().unwrap()), (0.01, 0.141));
        let c = certify_path(&path, &mut regions, &cyl);
        assert!(!c.ok, "a layer of the cylinder meets the shelf");
        assert!(c
            .violations
            .iter()
            .all(|v| (0.12..0.15).contains(&v.point[2])));
    }
}
