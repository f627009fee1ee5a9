//! The robot's body: what part of space a state (a point the planner visits) occupies.
//!
//! Two models:
//! * [`Body::Sphere`], the paper's: a ball of radius `R` around the state, 3D distances.
//!   Whatever lies within `R` of the state blocks it, floors included.
//! * [`Body::Cylinder`], the model of Nav2's costmaps (`robot_radius`,
//!   `min_obstacle_height`, `max_obstacle_height`): an upright cylinder of radius `R`
//!   over the state's `(x, y)` from `z_min` to `z_max`. An obstacle blocks the state when
//!   some point of it is within `R` horizontally of `(x, y)` and inside the band
//!   `[z_min, z_max]`, so a floor below `z_min` or a table top above `z_max` does not,
//!   while the table's legs do. The state's own z does not matter.

use serde::Serialize;

/// TurtleBot3 Waffle (and Waffle Pi) body: Nav2's `robot_radius` for the Waffle.
///
/// ROBOTIS gives the Waffle as 281 mm x 306 mm x 141 mm; its circumscribed radius about
/// the footprint's centre is `hypot(0.281, 0.306) / 2 = 0.208` m. ROBOTIS's navigation
/// parameters for the Waffle (turtlebot3_navigation2 `waffle.yaml`) use
/// `robot_radius: 0.22`, which we take: it covers the footprint with a little margin.
pub const WAFFLE_RADIUS: f64 = 0.22;
/// Lowest height that blocks a Waffle: a 1 cm floor clearance, so floor slabs (top at
/// z = 0) and carpets (z < 0) do not block it, while anything it could bump does.
pub const WAFFLE_Z_MIN: f64 = 0.01;
/// The Waffle's height, 141 mm (ROBOTIS specifications): anything wholly above it (a
/// table top) lets it pass underneath.
pub const WAFFLE_Z_MAX: f64 = 0.141;

/// What a state occupies. See the module docs for the two models.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Body {
    /// A ball of `radius` centred on the state (the paper's model).
    Sphere {
        /// Radius `R`, metres.
        radius: f64,
    },
    /// An upright cylinder of `radius` from `z_min` to `z_max` over the state's `(x, y)`.
    Cylinder {
        /// Radius `R`, metres.
        radius: f64,
        /// Lowest obstacle height that counts (floor clearance).
        z_min: f64,
        /// Highest obstacle height that counts (robot height).
        z_max: f64,
    },
}

impl Body {
    /// A TurtleBot3 Waffle as a cylinder ([`WAFFLE_RADIUS`], [`WAFFLE_Z_MIN`],
    /// [`WAFFLE_Z_MAX`]).
    pub fn waffle() -> Body {
        Body::Cylinder {
            radius: WAFFLE_RADIUS,
            z_min: WAFFLE_Z_MIN,
            z_max: WAFFLE_Z_MAX,
        }
    }

    /// The clearance `R` the body keeps.
    pub fn radius(&self) -> f64 {
        match *self {
            Body::Sphere { radius } | Body::Cylinder { radius, .. } => radius,
        }
    }

    /// The heights where an obstacle or a constraint region can block a state at
    /// `planning_height`, when states are checked against `reach` (a check radius at
    /// least `R`): `[h - reach, h + reach]` for the sphere, `[z_min, z_max]` for the
    /// cylinder. Sampling boxes of regions can be clipped to it: nothing outside counts.
    pub fn z_band(&self, planning_height: f64, reach: f64) -> (f64, f64) {
        match *self {
            Body::Sphere { .. } => (planning_height - reach, planning_height + reach),
            Body::Cylinder { z_min, z_max, .. } => (z_min, z_max),
        }
    }

    /// Checks the numbers, naming the bad one.
    pub fn validate(&self) -> Result<(), String> {
        let r = self.radius();
        if !(r.is_finite() && r >= 0.0) {
            return Err(format!("body radius {r} must be a finite number >= 0"));
        }
        if let Body::Cylinder { z_min, z_max, .. } = *self {
            if !(z_min.is_finite() && z_max.is_finite() && z_min <= z_max) {
                return Err(format!(
                    "body height band [{z_min}, {z_max}] must be finite with z_min <= z_max"
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_band_is_fixed_for_the_cylinder_and_follows_the_state_for_the_sphere() {
        assert_eq!(Body::waffle().z_band(5.0, 1.0), (0.01, 0.141));
        assert_eq!(
            Body::Sphere { radius: 0.2 }.z_band(0.1, 0.225),
            (0.1 - 0.225, 0.1 + 0.225)
        );
        // The Waffle's footprint fits inside the radius chosen.
        assert!(0.281f64.hypot(0.306) / 2.0 < WAFFLE_RADIUS);
        assert!(Body::Cylinder {
            radius: 0.2,
            z_min: 1.0,
            z_max: 0.5
        }
        .validate()
        .unwrap_err()
        .contains("[1, 0.5]"));
    }
}
