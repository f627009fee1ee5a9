//! Where sample points come from: a box, a seeded RNG, or a CSV file.

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::InputError;

/// Used when the predicate declares no bounding box and none is given: a 20 m x 20 m
/// floor, 2 m high, centred on the origin (rooms of the paper's house fit inside).
pub const DEFAULT_BOX: [f64; 6] = [-10.0, 10.0, -10.0, 10.0, 0.0, 2.0];

/// Parses `xmin,xmax,ymin,ymax,zmin,zmax`.
pub fn parse_box(text: &str) -> Result<[f64; 6], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 6 {
        return Err(format!(
            "expected 6 comma-separated numbers xmin,xmax,ymin,ymax,zmin,zmax, got {}",
            parts.len()
        ));
    }
    let mut b = [0.0; 6];
    for (i, p) in parts.iter().enumerate() {
        b[i] = p
            .parse::<f64>()
            .map_err(|_| format!("'{p}' is not a number"))?;
        if !b[i].is_finite() {
            return Err(format!("'{p}' is not finite"));
        }
    }
    for (axis, name) in ["x", "y", "z"].iter().enumerate() {
        if !(b[2 * axis + 1] - b[2 * axis]).is_finite() {
            return Err(format!(
                "the {name} span {} to {} is too large to sample (it overflows)",
                b[2 * axis],
                b[2 * axis + 1]
            ));
        }
        if b[2 * axis] > b[2 * axis + 1] {
            return Err(format!(
                "{name}min {} is above {name}max {}",
                b[2 * axis],
                b[2 * axis + 1]
            ));
        }
    }
    Ok(b)
}

/// `n` points uniform in the box, reproducible from `seed`. Never panics: a box whose
/// span overflows (-1e308 to 1e308) or whose ends are not finite still gives points
/// (a convex combination of the ends, which cannot overflow; NaN ends give NaN).
pub fn uniform_in_box(b: &[f64; 6], n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut coord = |lo: f64, hi: f64| {
        if hi > lo {
            let u: f64 = rng.random();
            // lo*(1-u) + hi*u rather than lo + (hi-lo)*u: hi - lo may be infinite.
            (lo * (1.0 - u) + hi * u).clamp(lo, hi)
        } else {
            lo
        }
    };
    (0..n)
        .map(|_| [coord(b[0], b[1]), coord(b[2], b[3]), coord(b[4], b[5])])
        .collect()
}

/// Reads `x,y,z` rows. A first line that is not numeric is a header; blank lines and
/// `#` comments are skipped; `nan` and `inf` are accepted (fuzz findings use them).
pub fn read_csv(path: &Path) -> anyhow::Result<Vec<[f64; 3]>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError(format!("cannot read points file {}: {e}", path.display())))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        match parsed {
            Ok(v) if v.len() == 3 => out.push([v[0], v[1], v[2]]),
            Ok(v) => {
                return Err(InputError(format!(
                    "{}:{}: expected 3 values x,y,z, found {}",
                    path.display(),
                    i + 1,
                    v.len()
                ))
                .into())
            }
            Err(_) if out.is_empty() && i == 0 => {} // header
            Err(_) => {
                return Err(InputError(format!(
                    "{}:{}: '{line}' is not three numbers x,y,z",
                    path.display(),
                    i + 1
                ))
                .into())
            }
        }
    }
    Ok(out)
}

/// A point as a CSV row that `read_csv` reads back (`nan`, `inf`, `-inf` included).
pub fn csv_row(p: &[f64; 3]) -> String {
    // Debug keeps exponents (1e308) and round-trips exactly; Display would print 309 digits.
    format!("{:?},{:?},{:?}", p[0], p[1], p[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_parse_and_name_their_mistakes() {
        assert_eq!(
            parse_box("0,1,-2,2,0,0.5").unwrap(),
            [0.0, 1.0, -2.0, 2.0, 0.0, 0.5]
        );
        assert!(parse_box("0,1,2").unwrap_err().contains("got 3"));
        assert!(parse_box("0,1,a,2,0,1").unwrap_err().contains("'a'"));
        assert!(parse_box("0,1,3,2,0,1")
            .unwrap_err()
            .contains("ymin 3 is above ymax 2"));
    }

    #[test]
    fn boxes_whose_span_overflows_are_sampled_without_panic_or_refused() {
        let huge = [-1e308, 1e308, -1.0, 1.0, 0.0, 0.0];
        let pts = uniform_in_box(&huge, 1000, 3);
        assert!(pts
            .iter()
            .all(|p| p[0].is_finite() && (-1e308..=1e308).contains(&p[0])));
        assert!(pts.iter().any(|p| p[0] > 1e307) && pts.iter().any(|p| p[0] < -1e307));
        let open = [f64::NEG_INFINITY, f64::INFINITY, 0.0, 1.0, 0.0, 1.0];
        assert_eq!(uniform_in_box(&open, 10, 0).len(), 10);
        assert!(parse_box("-1e308,1e308,0,1,0,1")
            .unwrap_err()
            .contains("overflows"));
    }

    #[test]
    fn sampling_is_seeded_and_inside() {
        let b = [0.0, 1.0, 10.0, 20.0, -1.0, -1.0];
        let a = uniform_in_box(&b, 200, 7);
        assert_eq!(a, uniform_in_box(&b, 200, 7));
        assert_ne!(a, uniform_in_box(&b, 200, 8));
        assert!(a
            .iter()
            .all(|p| (0.0..=1.0).contains(&p[0]) && (10.0..=20.0).contains(&p[1]) && p[2] == -1.0));
    }

    #[test]
    fn csv_with_header_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("p.csv");
        std::fs::write(&f, "x,y,z\n1,2,3\n\n# c\nnan,inf,-0\n").unwrap();
        let pts = read_csv(&f).unwrap();
        assert_eq!(pts.len(), 2);
        assert!(pts[1][0].is_nan() && pts[1][1] == f64::INFINITY);
        std::fs::write(&f, "1,2,3\n1,2\n").unwrap();
        let e = read_csv(&f).unwrap_err().to_string();
        assert!(e.contains("p.csv:2") && e.contains("found 2"), "{e}");
        std::fs::write(&f, "1,2,3\n1,b,3\n").unwrap();
        assert!(read_csv(&f)
            .unwrap_err()
            .to_string()
            .contains(":2: '1,b,3'"));
    }
}
