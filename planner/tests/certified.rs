//! Certified planning against regions with exact point and box tests, with answers
//! known from the geometry (computed here, not by the planner).

use std::time::{Duration, Instant};

use stpr_planner::body::Body;
use stpr_planner::certified::{
    certify_swept, plan_certified, CertifiedConfig, CertifiedProblem, CertifiedResult,
    CertifiedStatus,
};
use stpr_planner::geometry::{pose_xyz_rpy, Aabb, Point, Vector};
use stpr_planner::region::{BoxVerdict, FnBoxRegion, Region, ShapeRegion};
use stpr_planner::shape::Shape;
use stpr_planner::statics::Statics;

/// A closed axis-aligned box of forbidden space, with its exact box test.
#[derive(Clone, Copy)]
struct Slab([f64; 6]);

impl Slab {
    fn holds(&self, p: &Point) -> bool {
        let b = self.0;
        b[0] <= p.x && p.x <= b[1] && b[2] <= p.y && p.y <= b[3] && b[4] <= p.z && p.z <= b[5]
    }
    fn verdict(&self, q: &Aabb) -> BoxVerdict {
        let b = self.0;
        let (lo, hi) = ([b[0], b[2], b[4]], [b[1], b[3], b[5]]);
        if (0..3).any(|i| q.max[i] < lo[i] || q.min[i] > hi[i]) {
            BoxVerdict::Allowed
        } else if (0..3).all(|i| lo[i] <= q.min[i] && q.max[i] <= hi[i]) {
            BoxVerdict::Forbidden
        } else {
            BoxVerdict::Unknown
        }
    }
    /// Distance from a point to the slab (0 inside).
    fn distance(&self, p: &Point) -> f64 {
        let b = self.0;
        let d = |v: f64, lo: f64, hi: f64| (lo - v).max(v - hi).max(0.0);
        Vector::new(d(p.x, b[0], b[1]), d(p.y, b[2], b[3]), d(p.z, b[4], b[5])).norm()
    }
    fn region(self, name: &str) -> impl Region {
        FnBoxRegion {
            name: name.into(),
            bbox: Some(Aabb::from_bounds(self.0)),
            f: move |p: &Point| self.holds(p),
            g: move |q: &Aabb| self.verdict(q),
        }
    }
}

/// An annulus `r_in <= |(x, y) - c| <= r_out` over all heights (`r_in = 0`: a disk).
#[derive(Clone, Copy)]
struct Ring {
    c: (f64, f64),
    r_in: f64,
    r_out: f64,
}

impl Ring {
    fn holds(&self, p: &Point) -> bool {
        let d = (p.x - self.c.0).hypot(p.y - self.c.1);
        self.r_in <= d && d <= self.r_out
    }
    fn verdict(&self, q: &Aabb) -> BoxVerdict {
        // Nearest and farthest distances from the centre to the box's footprint.
        let near = |v: f64, lo: f64, hi: f64| (lo - v).max(v - hi).max(0.0);
        let far = |v: f64, lo: f64, hi: f64| (v - lo).abs().max((hi - v).abs());
        let dmin = near(self.c.0, q.min.x, q.max.x).hypot(near(self.c.1, q.min.y, q.max.y));
        let dmax = far(self.c.0, q.min.x, q.max.x).hypot(far(self.c.1, q.min.y, q.max.y));
        if dmin > self.r_out || dmax < self.r_in {
            BoxVerdict::Allowed
        } else if dmin >= self.r_in && dmax <= self.r_out {
            BoxVerdict::Forbidden
        } else {
            BoxVerdict::Unknown
        }
    }
    fn distance(&self, p: &Point) -> f64 {
        let d = (p.x - self.c.0).hypot(p.y - self.c.1);
        (self.r_in - d).max(d - self.r_out).max(0.0)
    }
    fn region(self, name: &str) -> impl Region {
        FnBoxRegion {
            name: name.into(),
            bbox: None,
            f: move |p: &Point| self.holds(p),
            g: move |q: &Aabb| self.verdict(q),
        }
    }
}

const R: f64 = 0.2;
const H: f64 = 0.1;

fn sphere() -> Body {
    Body::Sphere { radius: R }
}

fn cfg(min_cell: f64) -> CertifiedConfig {
    CertifiedConfig {
        min_cell,
        time_limit: Duration::from_secs(60),
        ..CertifiedConfig::default()
    }
}

fn plan(
    bounds: [f64; 4],
    shapes: &[(String, Shape)],
    regions: &mut [&mut dyn Region],
    body: Body,
    s: (f64, f64),
    g: (f64, f64),
    c: &CertifiedConfig,
) -> CertifiedResult {
    let problem = CertifiedProblem {
        bounds: Aabb::from_bounds([bounds[0], bounds[1], bounds[2], bounds[3], -1.0, 1.0]),
        planning_height: H,
        body,
        statics: &Statics::new(shapes, body, H),
        regions,
    };
    plan_certified(problem, Point::new(s.0, s.1, H), Point::new(g.0, g.1, H), c)
}

/// Dense samples along a path (1 mm apart).
fn dense(path: &[Point]) -> Vec<Point> {
    let mut out = Vec::new();
    for w in path.windows(2) {
        let n = ((w[1] - w[0]).norm() / 1e-3).ceil().max(1.0) as usize;
        for k in 0..=n {
            out.push(w[0] + (w[1] - w[0]) * (k as f64 / n as f64));
        }
    }
    out
}

/// A found path: starts and ends where asked, stays inside the bounds, and every dense
/// sample keeps at least R (3D, sphere) from every forbidden set, by the exact distances.
fn check_found(
    r: &CertifiedResult,
    s: (f64, f64),
    g: (f64, f64),
    bounds: [f64; 4],
    dist: &dyn Fn(&Point) -> f64,
) -> f64 {
    let CertifiedStatus::Found {
        path,
        length,
        proof,
    } = &r.status
    else {
        panic!("expected found, got {:?}", r.status.name())
    };
    assert!(!proof.cells.is_empty());
    assert_eq!((path[0].x, path[0].y), s);
    assert_eq!((path.last().unwrap().x, path.last().unwrap().y), g);
    let mut worst = f64::INFINITY;
    for p in dense(path) {
        assert!(p.x >= bounds[0] && p.x <= bounds[1] && p.y >= bounds[2] && p.y <= bounds[3]);
        worst = worst.min(dist(&p));
    }
    assert!(worst >= R, "clearance {worst} < R");
    *length
}

fn corridor_walls() -> Vec<(String, Shape)> {
    // World 6 x 3; walls at x in [2.5, 3.5] leave the only passage y in [1, 2].
    let wall = |y: f64| Shape::Box {
        pose: pose_xyz_rpy(3.0, y, 0.0, 0.0, 0.0, 0.0),
        size: Vector::new(1.0, 1.0, 4.0),
    };
    vec![("south".into(), wall(0.5)), ("north".into(), wall(2.5))]
}

/// The first blocker search of a cell is short and a cell a route needs gets the full
/// one later: that moves work, never an answer. Every problem here is decided the same
/// way with a quick search of 1, 8 or the full 150 queries.
#[test]
fn the_quick_blocker_search_changes_no_answer() {
    let walls = corridor_walls();
    for quick in [150, 8, 1] {
        let c = CertifiedConfig {
            quick_probe_budget: quick,
            ..cfg(0.005)
        };
        // A 2 mm sheet across the only passage: infeasible.
        let mut sheet = Slab([2.999, 3.001, 1.0, 2.0, -5.0, 5.0]).region("sheet");
        let r = plan(
            [0.0, 6.0, 0.0, 3.0],
            &walls,
            &mut [&mut sheet],
            sphere(),
            (1.0, 1.5),
            (5.0, 1.5),
            &c,
        );
        assert_eq!(r.status.name(), "infeasible", "quick {quick}: the sheet");
        // A ring round the goal: infeasible.
        let mut ring = Ring {
            c: (5.0, 3.0),
            r_in: 1.0,
            r_out: 1.01,
        }
        .region("ring");
        let r = plan(
            [0.0, 8.0, 0.0, 6.0],
            &[],
            &mut [&mut ring],
            sphere(),
            (1.0, 1.0),
            (5.0, 3.0),
            &c,
        );
        assert_eq!(r.status.name(), "infeasible", "quick {quick}: the ring");
        // A door 2R + 1 cm wide between two slabs: found at 1 mm cells (at 5 mm cells
        // it is undecided whatever the search), and the path keeps R.
        let c = CertifiedConfig {
            quick_probe_budget: quick,
            ..cfg(0.001)
        };
        let w = 2.0 * R + 0.01;
        let south = Slab([2.8, 3.2, 0.0, 1.5 - w / 2.0, -5.0, 5.0]);
        let north = Slab([2.8, 3.2, 1.5 + w / 2.0, 3.0, -5.0, 5.0]);
        let (mut a, mut b) = (south.region("south"), north.region("north"));
        let r = plan(
            [0.0, 6.0, 0.0, 3.0],
            &[],
            &mut [&mut a, &mut b],
            sphere(),
            (1.0, 1.5),
            (5.0, 1.5),
            &c,
        );
        assert_eq!(r.status.name(), "found", "quick {quick}: the door");
        check_found(&r, (1.0, 1.5), (5.0, 1.5), [0.0, 6.0, 0.0, 3.0], &|p| {
            south.distance(p).min(north.distance(p))
        });
    }
}

#[test]
fn sheets_across_the_only_passage_are_proved_infeasible() {
    let walls = corridor_walls();
    for t in [0.001, 0.005, 0.02] {
        let sheet = Slab([3.0 - t / 2.0, 3.0 + t / 2.0, 1.0, 2.0, -5.0, 5.0]);
        let mut reg = sheet.region("sheet");
        let r = plan(
            [0.0, 6.0, 0.0, 3.0],
            &walls,
            &mut [&mut reg],
            sphere(),
            (1.0, 1.5),
            (5.0, 1.5),
            &cfg(0.01),
        );
        let CertifiedStatus::Infeasible { proof } = &r.status else {
            panic!("sheet {t}: {:?}", r.status)
        };
        // The component holds the start, not the goal, and its wall cites the sheet.
        assert!(proof.reachable.iter().any(|(c, _)| c.contains(1.0, 1.5)));
        assert!(!proof.reachable.iter().any(|(c, _)| c.contains(5.0, 1.5)));
        assert!(
            proof
                .wall
                .iter()
                .any(|(_, b)| format!("{b:?}").contains("sheet")),
            "sheet {t}"
        );
        eprintln!("sheet {t}: {:?}", r.stats);
    }
    // Without the sheet the same world has a path, through the passage.
    let r = plan(
        [0.0, 6.0, 0.0, 3.0],
        &walls,
        &mut [],
        sphere(),
        (1.0, 1.5),
        (5.0, 1.5),
        &cfg(0.01),
    );
    let dist = |p: &Point| {
        walls
            .iter()
            .map(|(_, s)| s.distance(p))
            .fold(f64::INFINITY, f64::min)
    };
    check_found(&r, (1.0, 1.5), (5.0, 1.5), [0.0, 6.0, 0.0, 3.0], &dist);
}

#[test]
fn the_same_answer_at_several_minimum_cell_sizes() {
    let walls = corridor_walls();
    let sheet = Slab([2.9995, 3.0005, 1.0, 2.0, -5.0, 5.0]);
    for min_cell in [0.05, 0.01, 0.002] {
        let mut reg = sheet.region("sheet");
        let r = plan(
            [0.0, 6.0, 0.0, 3.0],
            &walls,
            &mut [&mut reg],
            sphere(),
            (1.0, 1.5),
            (5.0, 1.5),
            &cfg(min_cell),
        );
        assert_eq!(r.status.name(), "infeasible", "min cell {min_cell}");
    }
    let disk = Ring {
        c: (3.0, 1.5),
        r_in: 0.0,
        r_out: 0.6,
    };
    let mut lengths = Vec::new();
    for min_cell in [0.05, 0.01, 0.002] {
        let mut reg = disk.region("disk");
        let r = plan(
            [0.0, 6.0, 0.0, 3.0],
            &[],
            &mut [&mut reg],
            sphere(),
            (1.0, 1.5),
            (5.0, 1.5),
            &cfg(min_cell),
        );
        lengths.push(check_found(
            &r,
            (1.0, 1.5),
            (5.0, 1.5),
            [0.0, 6.0, 0.0, 3.0],
            &|p| disk.distance(p),
        ));
    }
    // No path is shorter than the taut string around the disk grown by R (two tangents
    // and an arc); a cell path may be longer, but not absurdly.
    let (d, rr) = (2.0f64, 0.6 + R);
    let tangent = (d * d - rr * rr).sqrt();
    let arc = rr * (std::f64::consts::PI - 2.0 * (rr / d).acos());
    let optimal = 2.0 * tangent + arc;
    assert!(
        lengths.iter().all(|&l| l >= optimal && l < 1.3 * optimal),
        "{lengths:?} vs {optimal}"
    );
}

#[test]
fn narrow_passages_are_found_or_undecided_never_infeasible() {
    // Two slabs leave a gap of width w around y = 1.5 for x in [2.8, 3.2].
    for (extra, min_cell, must_find) in [
        (0.01, 0.001, true),
        (0.005, 0.001, true),
        (0.001, 0.001, false),
        (0.001, 0.0002, true),
    ] {
        let w = 2.0 * R + extra;
        let south = Slab([2.8, 3.2, 0.0, 1.5 - w / 2.0, -5.0, 5.0]);
        let north = Slab([2.8, 3.2, 1.5 + w / 2.0, 3.0, -5.0, 5.0]);
        let (mut a, mut b) = (south.region("south"), north.region("north"));
        let c = CertifiedConfig {
            max_cells: 400_000,
            ..cfg(min_cell)
        };
        let r = plan(
            [0.0, 6.0, 0.0, 3.0],
            &[],
            &mut [&mut a, &mut b],
            sphere(),
            (1.0, 1.5),
            (5.0, 1.5),
            &c,
        );
        eprintln!(
            "gap 2R+{extra} min cell {min_cell}: {} {:?}",
            r.status.name(),
            r.stats
        );
        match &r.status {
            CertifiedStatus::Found { .. } => {
                check_found(&r, (1.0, 1.5), (5.0, 1.5), [0.0, 6.0, 0.0, 3.0], &|p| {
                    south.distance(p).min(north.distance(p))
                });
            }
            CertifiedStatus::Undecided {
                mixed_cells,
                min_cell: reached,
                ..
            } => {
                assert!(!must_find, "gap 2R+{extra} at {min_cell}: undecided");
                assert!(!mixed_cells.is_empty());
                assert!(*reached >= min_cell && *reached < 2.0 * min_cell);
            }
            other => panic!("gap 2R+{extra}: {other:?}"),
        }
    }
    // A gap of 2R - 1 mm is proved infeasible.
    let w = 2.0 * R - 0.001;
    let south = Slab([2.8, 3.2, 0.0, 1.5 - w / 2.0, -5.0, 5.0]);
    let north = Slab([2.8, 3.2, 1.5 + w / 2.0, 3.0, -5.0, 5.0]);
    let (mut a, mut b) = (south.region("south"), north.region("north"));
    let r = plan(
        [0.0, 6.0, 0.0, 3.0],
        &[],
        &mut [&mut a, &mut b],
        sphere(),
        (1.0, 1.5),
        (5.0, 1.5),
        &cfg(0.001),
    );
    assert_eq!(r.status.name(), "infeasible");
}

#[test]
fn a_ring_around_a_free_goal_is_infeasible() {
    let ring = Ring {
        c: (5.0, 3.0),
        r_in: 1.0,
        r_out: 1.05,
    };
    let mut reg = ring.region("ring");
    let r = plan(
        [0.0, 8.0, 0.0, 6.0],
        &[],
        &mut [&mut reg],
        sphere(),
        (1.0, 1.0),
        (5.0, 3.0),
        &cfg(0.01),
    );
    let CertifiedStatus::Infeasible { proof } = &r.status else {
        panic!("{:?}", r.status.name())
    };
    assert!(!proof.wall.is_empty());
    // From inside, the goal side: the same.
    let mut reg = ring.region("ring");
    let r = plan(
        [0.0, 8.0, 0.0, 6.0],
        &[],
        &mut [&mut reg],
        sphere(),
        (5.0, 3.0),
        (1.0, 1.0),
        &cfg(0.01),
    );
    assert_eq!(r.status.name(), "infeasible");
    // A gap in the ring (a second, narrower ring does not close it): found.
    let mut reg = Ring {
        c: (5.0, 3.0),
        r_in: 1.0,
        r_out: 1.05,
    }
    .region("ring");
    let r = plan(
        [0.0, 8.0, 0.0, 6.0],
        &[],
        &mut [&mut reg],
        sphere(),
        (1.0, 1.0),
        (7.0, 5.5),
        &cfg(0.01),
    );
    check_found(&r, (1.0, 1.0), (7.0, 5.5), [0.0, 8.0, 0.0, 6.0], &|p| {
        ring.distance(p)
    });
}

#[test]
fn nested_and_disjoint_regions() {
    let outer = Ring {
        c: (3.0, 1.5),
        r_in: 0.0,
        r_out: 0.8,
    };
    let inner = Ring {
        c: (3.0, 1.5),
        r_in: 0.0,
        r_out: 0.3,
    };
    let other = Slab([4.5, 4.7, 0.0, 1.0, -5.0, 5.0]);
    let (mut a, mut b, mut c) = (
        outer.region("outer"),
        inner.region("inner"),
        other.region("other"),
    );
    let r = plan(
        [0.0, 6.0, 0.0, 3.0],
        &[],
        &mut [&mut a, &mut b, &mut c],
        sphere(),
        (0.5, 1.5),
        (5.5, 0.5),
        &cfg(0.01),
    );
    let dist = |p: &Point| {
        outer
            .distance(p)
            .min(inner.distance(p))
            .min(other.distance(p))
    };
    check_found(&r, (0.5, 1.5), (5.5, 0.5), [0.0, 6.0, 0.0, 3.0], &dist);
    // A start inside the nested disks is proved invalid.
    let (mut a, mut b) = (outer.region("outer"), inner.region("inner"));
    let r = plan(
        [0.0, 6.0, 0.0, 3.0],
        &[],
        &mut [&mut a, &mut b],
        sphere(),
        (3.0, 1.5),
        (5.5, 0.5),
        &cfg(0.01),
    );
    assert_eq!(r.status.name(), "invalid_start");
    // A goal 1 cm closer than R to the disk is proved invalid too (the point itself is free).
    let (mut a, mut b) = (outer.region("outer"), inner.region("inner"));
    let r = plan(
        [0.0, 6.0, 0.0, 3.0],
        &[],
        &mut [&mut a, &mut b],
        sphere(),
        (0.5, 0.5),
        (3.0 + 0.8 + R - 0.01, 1.5),
        &cfg(0.01),
    );
    assert_eq!(r.status.name(), "invalid_goal");
}

#[test]
fn regions_outside_the_body_band_have_no_effect() {
    // A wall across the whole world, but above the sphere's band [H - R, H + R] or below it.
    for (z0, z1) in [(H + R + 0.01, 3.0), (-3.0, H - R - 0.01)] {
        let wall = Slab([2.9, 3.1, 0.0, 3.0, z0, z1]);
        let mut reg = wall.region("wall");
        let r = plan(
            [0.0, 6.0, 0.0, 3.0],
            &[],
            &mut [&mut reg],
            sphere(),
            (1.0, 1.5),
            (5.0, 1.5),
            &cfg(0.01),
        );
        let len = check_found(&r, (1.0, 1.5), (5.0, 1.5), [0.0, 6.0, 0.0, 3.0], &|p| {
            wall.distance(p)
        });
        assert!((len - 4.0).abs() < 1e-9, "straight: {len}");
    }
    // Reaching into the band, the same wall makes it infeasible.
    let wall = Slab([2.9, 3.1, 0.0, 3.0, H + R - 0.01, 3.0]);
    let mut reg = wall.region("wall");
    let r = plan(
        [0.0, 6.0, 0.0, 3.0],
        &[],
        &mut [&mut reg],
        sphere(),
        (1.0, 1.5),
        (5.0, 1.5),
        &cfg(0.01),
    );
    assert_eq!(r.status.name(), "infeasible");
    // The cylinder body: a table top above z_max and a carpet below z_min do not block.
    let body = Body::Cylinder {
        radius: R,
        z_min: 0.01,
        z_max: 0.141,
    };
    let top = Slab([2.0, 4.0, 0.0, 3.0, 0.15, 0.2]);
    let carpet = Slab([0.0, 6.0, 0.0, 3.0, -0.1, 0.005]);
    let legs = Slab([2.9, 3.1, 0.0, 3.0, 0.0, 0.15]);
    let (mut a, mut b) = (top.region("top"), carpet.region("carpet"));
    let r = plan(
        [0.0, 6.0, 0.0, 3.0],
        &[],
        &mut [&mut a, &mut b],
        body,
        (1.0, 1.5),
        (5.0, 1.5),
        &cfg(0.01),
    );
    assert_eq!(r.status.name(), "found");
    let (mut a, mut b, mut c) = (
        top.region("top"),
        carpet.region("carpet"),
        legs.region("legs"),
    );
    let r = plan(
        [0.0, 6.0, 0.0, 3.0],
        &[],
        &mut [&mut a, &mut b, &mut c],
        body,
        (1.0, 1.5),
        (5.0, 1.5),
        &cfg(0.01),
    );
    assert_eq!(r.status.name(), "infeasible");
}

#[test]
fn regions_that_cannot_answer_boxes_leave_it_undecided_not_proved() {
    // A region with only the default box answer (Unknown for every box), even though
    // its claimed bounding box would have allowed most of the world: not trusted.
    let disk = Ring {
        c: (3.0, 1.5),
        r_in: 0.0,
        r_out: 0.5,
    };
    let mut reg = stpr_planner::region::FnRegion {
        name: "opaque".into(),
        bbox: Some(Aabb::from_bounds([2.5, 3.5, 0.0, 3.0, -5.0, 5.0])),
        f: move |p: &Point| disk.holds(p),
    };
    // No cell is FREE and none is proved blocked: neither answer is a proof.
    let r = plan(
        [0.0, 6.0, 0.0, 3.0],
        &[],
        &mut [&mut reg],
        sphere(),
        (1.0, 1.5),
        (5.0, 1.5),
        &cfg(0.05),
    );
    assert_eq!(r.status.name(), "undecided");
}

#[test]
fn the_swept_certificate_proves_a_detour_and_refuses_a_path_into_a_region() {
    let disk = Ring {
        c: (3.0, 1.5),
        r_in: 0.0,
        r_out: 0.5,
    };
    let p = |x: f64, y: f64| Point::new(x, y, H);
    // Around the disk with 5 cm to spare: proved.
    let m = 0.5 + R + 0.05;
    let detour = [p(1.0, 1.5), p(2.0, 1.5 + m), p(4.0, 1.5 + m), p(5.0, 1.5)];
    assert!(dense(&detour).iter().all(|q| disk.distance(q) >= R + 0.04));
    let mut reg = disk.region("disk");
    let c = certify_swept(&detour, &mut [&mut reg], sphere(), H, 0.002);
    assert!(
        c.ok && c.unproved.is_empty() && c.allowed_boxes > 0,
        "{c:?}"
    );
    // 1 mm into the region (the body overlaps the disk by 1 mm): refused, and the boxes
    // left unproved are near the overlap.
    let m = 0.5 + R - 0.001;
    let bad = [p(1.0, 1.5 + m), p(5.0, 1.5 + m)];
    let mut reg = disk.region("disk");
    let c = certify_swept(&bad, &mut [&mut reg], sphere(), H, 0.002);
    assert!(!c.ok && !c.unproved.is_empty());
    for b in &c.unproved {
        assert!(
            (b.center().x - 3.0).abs() < 0.2 && b.center().y > 1.5 + 0.4,
            "{b:?}"
        );
    }
    // A static shape as a region: a box 1 cm from the body is fine, 1 mm into it is not.
    let shape = Shape::Box {
        pose: pose_xyz_rpy(3.0, 0.5, 0.0, 0.0, 0.0, 0.0),
        size: Vector::new(1.0, 1.0, 1.0),
    };
    for (gap, ok) in [(0.01, true), (-0.001, false)] {
        let y = 1.0 + R + gap;
        let mut sr = ShapeRegion {
            name: "box".into(),
            shape: shape.clone(),
        };
        let c = certify_swept(&[p(1.0, y), p(5.0, y)], &mut [&mut sr], sphere(), H, 0.001);
        assert_eq!(c.ok, ok, "gap {gap}");
    }
}

#[test]
fn shape_regions_classify_boxes_exactly_enough() {
    let shape = Shape::Sphere {
        center: Point::new(0.0, 0.0, 0.0),
        radius: 1.0,
    };
    let mut sr = ShapeRegion {
        name: "ball".into(),
        shape,
    };
    let v = sr.classify_boxes(&[
        Aabb::from_bounds([-0.5, 0.5, -0.5, 0.5, -0.5, 0.5]),
        Aabb::from_bounds([2.0, 3.0, 0.0, 1.0, 0.0, 1.0]),
        Aabb::from_bounds([0.5, 1.5, -0.1, 0.1, -0.1, 0.1]),
    ]);
    assert_eq!(
        v,
        vec![
            BoxVerdict::Forbidden,
            BoxVerdict::Allowed,
            BoxVerdict::Unknown
        ]
    );
}

#[test]
fn a_house_sized_problem() {
    // 15 x 10 m, R 0.2, a disk of radius 1.5 in the middle and a wall with a door.
    let disk = Ring {
        c: (7.5, 5.0),
        r_in: 0.0,
        r_out: 1.5,
    };
    let wall_a = Slab([11.0, 11.2, 0.0, 6.0, -5.0, 5.0]);
    let wall_b = Slab([11.0, 11.2, 7.0, 10.0, -5.0, 5.0]);
    let (mut a, mut b, mut c) = (
        disk.region("disk"),
        wall_a.region("wall a"),
        wall_b.region("wall b"),
    );
    let t = Instant::now();
    let r = plan(
        [0.0, 15.0, 0.0, 10.0],
        &[],
        &mut [&mut a, &mut b, &mut c],
        sphere(),
        (1.0, 1.0),
        (14.0, 9.0),
        &cfg(0.01),
    );
    let secs = t.elapsed().as_secs_f64();
    let dist = |p: &Point| {
        disk.distance(p)
            .min(wall_a.distance(p))
            .min(wall_b.distance(p))
    };
    let len = check_found(&r, (1.0, 1.0), (14.0, 9.0), [0.0, 15.0, 0.0, 10.0], &dist);
    eprintln!(
        "house: found, length {len:.3} m in {secs:.3} s, {:?}",
        r.stats
    );
}

#[test]
fn rrt_star_inside_the_free_cells_keeps_r_from_a_disk_it_never_sampled() {
    use stpr_planner::certified::FreeSpace;
    use stpr_planner::rrtstar::{plan_in, EdgeValidity, RrtProblem, RrtStarConfig};
    // A disk of radius 0.5 at (3, 1.5) on the straight line, known only by box queries.
    let disk = Ring {
        c: (3.0, 1.5),
        r_in: 0.0,
        r_out: 0.5,
    };
    let mut reg = disk.region("disk");
    let bounds = [0.0, 6.0, 0.0, 3.0];
    let r = plan(
        bounds,
        &[],
        &mut [&mut reg],
        sphere(),
        (1.0, 1.5),
        (5.0, 1.5),
        &cfg(0.01),
    );
    assert_eq!(r.status.name(), "found");
    let space = FreeSpace::new(r.free_cells(), R);
    // An edge through the disk is refused; one that goes round it far enough is not.
    let (a, b) = (Point::new(1.0, 1.5, H), Point::new(5.0, 1.5, H));
    assert!(!space.edge_valid(&a, &b));
    assert!(space.edge_valid(&a, &Point::new(1.0, 2.6, H)));
    let st = plan_in(
        &RrtProblem {
            start: a,
            goal: b,
            goal_tolerance: 0.1,
            bounds: Aabb::from_bounds([0.0, 6.0, 0.0, 3.0, H, H]),
        },
        &RrtStarConfig {
            max_iterations: 5000,
            seed: 3,
            ..Default::default()
        },
        &space,
    );
    let plan = st.plan().expect("RRT* finds the way round the disk");
    let worst = dense(&plan.path)
        .iter()
        .map(|p| disk.distance(p))
        .fold(f64::INFINITY, f64::min);
    assert!(worst >= R, "RRT*'s path comes {worst} m from the disk");
    assert!(plan.path.windows(2).all(|w| space.edge_valid(&w[0], &w[1])));
}

#[test]
fn static_walls_block_the_cylinder_so_a_narrow_door_is_proved_closed() {
    // The cylinder body's static shapes: a wall with a door narrower than 2R is proved
    // infeasible by the walls alone (the cells in the door are within R of a jamb).
    let cyl = Body::Cylinder {
        radius: R,
        z_min: 0.01,
        z_max: 0.141,
    };
    let wall = |y0: f64, y1: f64| Shape::Box {
        pose: pose_xyz_rpy(3.0, 0.5 * (y0 + y1), 1.0, 0.0, 0.0, 0.0),
        size: Vector::new(0.2, y1 - y0, 2.0),
    };
    for (door, want) in [(2.0 * R - 0.02, "infeasible"), (2.0 * R + 0.02, "found")] {
        let shapes = vec![
            ("south".to_string(), wall(0.0, 1.5 - door / 2.0)),
            ("north".to_string(), wall(1.5 + door / 2.0, 3.0)),
        ];
        let r = plan(
            [0.0, 6.0, 0.0, 3.0],
            &shapes,
            &mut [],
            cyl,
            (1.0, 1.5),
            (5.0, 1.5),
            &cfg(0.002),
        );
        assert_eq!(r.status.name(), want, "door {door}: {:?}", r.stats);
        if want == "found" {
            let CertifiedStatus::Found { path, .. } = &r.status else {
                unreachable!()
            };
            // Horizontal clearance from the two wall rectangles, by hand.
            let rect = |p: &Point, y0: f64, y1: f64| {
                let dx = (2.9 - p.x).max(p.x - 3.1).max(0.0);
                let dy = (y0 - p.y).max(p.y - y1).max(0.0);
                dx.hypot(dy)
            };
            let worst = dense(path)
                .iter()
                .map(|p| rect(p, 0.0, 1.5 - door / 2.0).min(rect(p, 1.5 + door / 2.0, 3.0)))
                .fold(f64::INFINITY, f64::min);
            assert!(worst >= R, "the path comes {worst} m from a jamb");
        }
    }
}

/// The budgets hold: with a cell budget too small for a narrow gap the answer is
/// undecided naming the cell budget, and the decomposition never has more leaves than
/// the budget (or than the first grid, which is always made); with no time at all it is undecided naming the time budget after the
/// first round. With the budgets lifted the same problem is found (2R + 5 mm gap).
#[test]
fn the_cell_and_time_budgets_are_honoured_and_named() {
    let w = 2.0 * R + 0.005;
    let south = Slab([2.8, 3.2, 0.0, 1.5 - w / 2.0, -5.0, 5.0]);
    let north = Slab([2.8, 3.2, 1.5 + w / 2.0, 3.0, -5.0, 5.0]);
    let run = |c: &CertifiedConfig| {
        let (mut a, mut b) = (south.region("south"), north.region("north"));
        plan(
            [0.0, 6.0, 0.0, 3.0],
            &[],
            &mut [&mut a, &mut b],
            sphere(),
            (1.0, 1.5),
            (5.0, 1.5),
            c,
        )
    };
    let open = run(&cfg(0.001));
    assert_eq!(open.status.name(), "found", "{:?}", open.stats);
    let needed = open.stats.cells;
    // The first grid (cells of side R: 30 x 15) is always made.
    let roots = 450;
    assert!(needed > roots + 100, "{needed}");
    for max_cells in [
        roots + (needed - roots) / 3,
        roots + (needed - roots) / 2,
        needed - 4,
    ] {
        let r = run(&CertifiedConfig {
            max_cells,
            ..cfg(0.001)
        });
        assert!(
            r.stats.cells <= max_cells,
            "{} > {max_cells}",
            r.stats.cells
        );
        match &r.status {
            CertifiedStatus::Undecided { reason, .. } => {
                assert!(reason.contains("cell budget"), "{reason}");
                // The budget was used, not given up early: another split would not fit.
                assert!(
                    r.stats.cells + 3 > max_cells,
                    "{} of {max_cells}",
                    r.stats.cells
                );
            }
            // Splitting fewer cells per round can reach a proof with fewer leaves.
            CertifiedStatus::Found { .. } => assert!(r.stats.cells <= max_cells),
            other => panic!("{other:?}"),
        }
    }
    let r = run(&CertifiedConfig {
        time_limit: Duration::ZERO,
        ..cfg(0.001)
    });
    let CertifiedStatus::Undecided { reason, .. } = &r.status else {
        panic!("{:?}", r.status.name())
    };
    assert!(reason.contains("time budget"), "{reason}");
    assert_eq!(r.stats.rounds, 1);
}

/// Everything farther than `half` from the line y = x (a 45 degree corridor of width
/// `2 half`), at all heights, with its exact box test: over a box, (x - y) / sqrt 2
/// ranges over [(x0 - y1), (x1 - y0)] / sqrt 2.
#[derive(Clone, Copy)]
struct Diagonal {
    half: f64,
}

impl Diagonal {
    fn offset(p: &Point) -> f64 {
        (p.x - p.y) / 2f64.sqrt()
    }
    fn region(self) -> impl Region {
        FnBoxRegion {
            name: "outside_the_corridor".into(),
            bbox: None,
            f: move |p: &Point| Diagonal::offset(p).abs() > self.half,
            g: move |q: &Aabb| {
                let lo = (q.min.x - q.max.y) / 2f64.sqrt();
                let hi = (q.max.x - q.min.y) / 2f64.sqrt();
                if -self.half <= lo && hi <= self.half {
                    BoxVerdict::Allowed
                } else if lo > self.half || hi < -self.half {
                    BoxVerdict::Forbidden
                } else {
                    BoxVerdict::Unknown
                }
            },
        }
    }
    /// Distance from a point inside the corridor to the forbidden set (0 outside).
    fn clearance(&self, p: &Point) -> f64 {
        (self.half - Diagonal::offset(p).abs()).max(0.0)
    }
}

/// The body's clearance is a disk: a cell is FREE when the points within R of it (a
/// rounded rectangle) are allowed, not the square of side cell + 2R, whose corners
/// reach 0.41 R (8 cm here) past the disk on a diagonal. Corridors at 45 degrees with
/// 1 to 3 cm to spare are found with a proof, the path checked every 1 mm against the
/// exact distance; a corridor narrower than the body is never found.
#[test]
fn diagonal_corridors_a_little_wider_than_the_body_are_found() {
    for (spare, min_cell) in [(0.03, 0.01), (0.02, 0.005), (0.01, 0.0025)] {
        let corridor = Diagonal {
            half: R + spare / 2.0,
        };
        let mut region = corridor.region();
        let r = plan(
            [0.0, 5.0, 0.0, 5.0],
            &[],
            &mut [&mut region],
            sphere(),
            (1.0, 1.0),
            (4.0, 4.0),
            &cfg(min_cell),
        );
        eprintln!("spare {spare}: {} {:?}", r.status.name(), r.stats);
        let length = check_found(&r, (1.0, 1.0), (4.0, 4.0), [0.0, 5.0, 0.0, 5.0], &|p| {
            corridor.clearance(p)
        });
        // Nearly straight: the straight line is 3 sqrt 2.
        assert!(length < 3.0 * 2f64.sqrt() * 1.01, "{length}");
    }
    let narrow = Diagonal { half: R - 0.005 };
    let mut region = narrow.region();
    let r = plan(
        [0.0, 5.0, 0.0, 5.0],
        &[],
        &mut [&mut region],
        sphere(),
        (1.0, 1.0),
        (4.0, 4.0),
        &cfg(0.01),
    );
    assert_ne!(r.status.name(), "found");
}

/// Thin and horizontal barriers across the whole room and beyond (no way round), each proved
/// infeasible: a forbidden line `x == 3` (measure zero: only a box of zero width is
/// Forbidden), a band 0.1 mm wide, and horizontal sheets 0.5, 1 and 5 mm thick at
/// 5 cm above the planning height over x in [2.9, 3.1]. Solved by hand: the sphere
/// (radius R at height H) is within R of the sheet wherever its centre is within
/// sqrt(R^2 - 0.05^2) = 0.19 m of the strip, and that band crosses every y. A shelf
/// just above the body's reach and a film just below it change nothing: found, the
/// path checked every 1 mm against the exact 3D distances.
#[test]
fn lines_bands_and_horizontal_sheets_are_proved_to_block() {
    let bounds = [0.0, 6.0, 0.0, 3.0];
    let run = |reg: &mut dyn Region| {
        plan(
            bounds,
            &[],
            &mut [reg],
            sphere(),
            (1.0, 1.5),
            (5.0, 1.5),
            &cfg(0.01),
        )
    };
    let expect_wall = |r: &CertifiedResult, what: &str| {
        let CertifiedStatus::Infeasible { proof } = &r.status else {
            panic!("{what}: {:?} {:?}", r.status, r.stats)
        };
        assert!(!proof.reachable.iter().any(|(c, _)| c.contains(5.0, 1.5)));
        assert!(!proof.wall.is_empty(), "{what}");
        eprintln!("{what}: {:?}", r.stats);
    };
    let mut line = FnBoxRegion {
        name: "line".into(),
        bbox: None,
        f: |p: &Point| p.x == 3.0,
        g: |q: &Aabb| {
            if q.min.x == 3.0 && q.max.x == 3.0 {
                BoxVerdict::Forbidden
            } else if q.min.x <= 3.0 && 3.0 <= q.max.x {
                BoxVerdict::Unknown
            } else {
                BoxVerdict::Allowed
            }
        },
    };
    expect_wall(&run(&mut line), "the line x == 3");
    let band = Slab([3.0 - 0.00005, 3.0 + 0.00005, -5.0, 8.0, -5.0, 5.0]);
    expect_wall(&run(&mut band.region("band")), "a 0.1 mm band");
    for t in [0.0005, 0.001, 0.005] {
        let z = H + 0.05;
        let sheet = Slab([2.9, 3.1, -5.0, 8.0, z - t / 2.0, z + t / 2.0]);
        expect_wall(
            &run(&mut sheet.region("sheet")),
            &format!("a {t} m horizontal sheet"),
        );
    }
    for (what, z0, z1) in [
        ("shelf", H + R + 0.01, H + R + 0.02),
        ("film", H - R - 0.02, H - R - 0.01),
    ] {
        let s = Slab([2.0, 4.0, 0.0, 3.0, z0, z1]);
        let r = run(&mut s.region(what));
        check_found(&r, (1.0, 1.5), (5.0, 1.5), bounds, &|p| s.distance(p));
    }
}

/// Doors half a millimetre either side of 2R are decided with the default settings
/// (1 cm cells): the stuck route's cells go finer where the decision is stuck, not the
/// whole component. By hand: a state in the middle of a door of width 2R + 0.5 mm keeps
/// R + 0.25 mm from both jambs, so a path through it exists (found, checked every 1 mm
/// against the exact distances to the wall rectangles); in a door of 2R - 0.5 mm every
/// state is within R - 0.25 mm of a jamb (infeasible).
#[test]
fn doors_half_a_millimetre_from_2r_are_decided_with_default_settings() {
    let wall = |y0: f64, y1: f64| Shape::Box {
        pose: pose_xyz_rpy(3.0, 0.5 * (y0 + y1), 1.0, 0.0, 0.0, 0.0),
        size: Vector::new(0.2, y1 - y0, 2.0),
    };
    let cyl = Body::Cylinder {
        radius: R,
        z_min: 0.01,
        z_max: 0.141,
    };
    for body in [sphere(), cyl] {
        for (door, want) in [
            (2.0 * R + 0.0005, "found"),
            (2.0 * R - 0.0005, "infeasible"),
        ] {
            let (south, north) = (1.5 - door / 2.0, 1.5 + door / 2.0);
            let shapes = vec![
                ("south".to_string(), wall(0.0, south)),
                ("north".to_string(), wall(north, 3.0)),
            ];
            let c = CertifiedConfig::default();
            let r = plan(
                [0.0, 6.0, 0.0, 3.0],
                &shapes,
                &mut [],
                body,
                (1.0, 1.5),
                (5.0, 1.5),
                &c,
            );
            eprintln!("{body:?} door {door}: {} {:?}", r.status.name(), r.stats);
            assert_eq!(
                r.status.name(),
                want,
                "{body:?} door {door}: {:?}",
                r.status
            );
            assert!(r.stats.cells <= c.max_cells);
            if let CertifiedStatus::Found { path, .. } = &r.status {
                let rect = |p: &Point, y0: f64, y1: f64| {
                    let dx = (2.9 - p.x).max(p.x - 3.1).max(0.0);
                    let dy = (y0 - p.y).max(p.y - y1).max(0.0);
                    dx.hypot(dy)
                };
                let worst = dense(path)
                    .iter()
                    .map(|p| rect(p, 0.0, south).min(rect(p, north, 3.0)))
                    .fold(f64::INFINITY, f64::min);
                assert!(worst >= R, "the path comes {worst} m from a jamb");
            }
        }
    }
}
