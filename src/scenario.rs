//! Scenario files (TOML): the world, the task, the robot, the user's instructions, and
//! what the outcome should be.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use stpr_planner::body::Body;
use stpr_planner::world::{load_world_cached, ModelPath, World};

use crate::InputError;

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Expected {
    Solvable,
    Unsolvable,
}

/// How the robot's body is modelled (see `stpr_planner::body`).
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BodyModel {
    /// An upright cylinder of the robot radius over a height band, as Nav2's costmaps
    /// model a robot: floors below the band and table tops above it do not block.
    #[default]
    Cylinder,
    /// The paper's model: a sphere of the robot radius at the planning height.
    Sphere,
}

impl std::str::FromStr for BodyModel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "cylinder" => Ok(BodyModel::Cylinder),
            "sphere" => Ok(BodyModel::Sphere),
            _ => Err(format!("unknown body model '{s}' (cylinder or sphere)")),
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneObject {
    pub name: String,
    pub position: [f64; 3],
    /// Extent (x, y, z) of the object, if it has one worth telling the LLM.
    #[serde(default)]
    pub size: Option<[f64; 3]>,
    #[serde(default)]
    pub description: String,
    /// Free-form parameters (numbers or text), shown to the LLM in order.
    #[serde(default)]
    pub params: toml::Table,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Room {
    pub name: String,
    /// xmin, xmax, ymin, ymax.
    pub bounds: [f64; 4],
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstraintSpec {
    /// Names the predicate: `is_in_constraints_<object>`.
    pub object: String,
    /// The user's "don't do that", in plain language.
    pub instruction: String,
    #[serde(default)]
    pub params: toml::Table,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// The SDF world, relative to the scenario file.
    pub world: PathBuf,
    #[serde(default)]
    pub model_path: Vec<PathBuf>,
    /// The system instruction's first line ("You are a robot ...").
    pub role: String,
    pub start: [f64; 3],
    pub goal: [f64; 3],
    #[serde(default = "default_goal_tolerance")]
    pub goal_tolerance: f64,
    pub robot_radius: f64,
    /// The body model (default: the upright cylinder).
    #[serde(default)]
    pub body: BodyModel,
    /// Cylinder: the lowest height that blocks the robot (default: a TurtleBot3
    /// Waffle's 1 cm floor clearance).
    #[serde(default = "default_floor_clearance")]
    pub robot_floor_clearance: f64,
    /// Cylinder: the robot's height (default: a TurtleBot3 Waffle's 0.141 m).
    #[serde(default = "default_robot_height")]
    pub robot_height: f64,
    /// z of the plane the robot plans in (the sphere's centre; where paths are drawn).
    pub planning_height: f64,
    #[serde(default = "default_resolution")]
    pub resolution: f64,
    pub expected: Expected,
    #[serde(default)]
    pub facts: Vec<String>,
    #[serde(default)]
    pub objects: Vec<SceneObject>,
    #[serde(default)]
    pub rooms: Vec<Room>,
    pub constraints: Vec<ConstraintSpec>,
    /// Stored LLM replies for offline replay (default: `<file stem>.replies.json`).
    #[serde(default)]
    pub replies: Option<PathBuf>,
    #[serde(skip)]
    pub file: PathBuf,
}

fn default_floor_clearance() -> f64 {
    stpr_planner::body::WAFFLE_Z_MIN
}
fn default_robot_height() -> f64 {
    stpr_planner::body::WAFFLE_Z_MAX
}

fn default_goal_tolerance() -> f64 {
    0.1
}
fn default_resolution() -> f64 {
    0.05
}

fn is_identifier(s: &str) -> bool {
    let mut c = s.chars();
    c.next().is_some_and(|f| f.is_ascii_lowercase() || f == '_')
        && c.all(|ch| ch.is_ascii_lowercase() || ch.is_ascii_digit() || ch == '_')
}

impl Scenario {
    /// Reads and checks a scenario; every error names the file and the field.
    pub fn load(path: &Path) -> Result<Scenario, InputError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| InputError(format!("cannot read scenario {}: {e}", path.display())))?;
        let mut s: Scenario = toml::from_str(&text)
            .map_err(|e| InputError(format!("{}: {}", path.display(), e.to_string().trim_end())))?;
        s.file = path.to_path_buf();
        let bad = |field: &str, msg: String| {
            InputError(format!("{}: field `{field}`: {msg}", path.display()))
        };
        if !(s.robot_radius > 0.0 && s.robot_radius.is_finite()) {
            return Err(bad(
                "robot_radius",
                format!(
                    "must be a positive number of metres, got {}",
                    s.robot_radius
                ),
            ));
        }
        if !(s.resolution > 0.0 && s.resolution.is_finite()) {
            return Err(bad(
                "resolution",
                format!("must be positive, got {}", s.resolution),
            ));
        }
        if !(s.robot_floor_clearance.is_finite()
            && s.robot_height.is_finite()
            && s.robot_floor_clearance < s.robot_height)
        {
            return Err(bad(
                "robot_height",
                format!(
                    "must be above robot_floor_clearance ({}), got {}",
                    s.robot_floor_clearance, s.robot_height
                ),
            ));
        }
        if s.goal_tolerance < 0.0 {
            return Err(bad(
                "goal_tolerance",
                format!("must not be negative, got {}", s.goal_tolerance),
            ));
        }
        if !s.world_path().exists() {
            return Err(bad(
                "world",
                format!("{} does not exist", s.world_path().display()),
            ));
        }
        if s.constraints.is_empty() {
            return Err(bad(
                "constraints",
                "at least one [[constraints]] entry is needed".into(),
            ));
        }
        for (i, c) in s.constraints.iter().enumerate() {
            if !is_identifier(&c.object) {
                return Err(bad(
                    &format!("constraints[{i}].object"),
                    format!("'{}' must be a lowercase Python identifier (it names is_in_constraints_<object>)", c.object),
                ));
            }
        }
        for (i, r) in s.rooms.iter().enumerate() {
            if r.bounds[0] > r.bounds[1] || r.bounds[2] > r.bounds[3] {
                return Err(bad(
                    &format!("rooms[{i}].bounds"),
                    "must be xmin, xmax, ymin, ymax with min <= max".into(),
                ));
            }
        }
        Ok(s)
    }

    /// Loads the scenario and its SDF world; a world that does not load is an
    /// [`InputError`] naming the scenario's `world` field.
    pub fn load_with_world(path: &Path) -> Result<(Scenario, World), InputError> {
        let s = Scenario::load(path)?;
        let wp = s.world_path();
        let world = load_world_cached(&wp, &ModelPath::for_file(&wp, &s.model_paths()))
            .map_err(|e| InputError(format!("{} (field `world` of {})", e, path.display())))?;
        Ok((s, world))
    }

    /// The robot's body under `model` (the scenario's own when `None`).
    pub fn body(&self, model: Option<BodyModel>) -> Body {
        match model.unwrap_or(self.body) {
            BodyModel::Cylinder => Body::Cylinder {
                radius: self.robot_radius,
                z_min: self.robot_floor_clearance,
                z_max: self.robot_height,
            },
            BodyModel::Sphere => Body::Sphere {
                radius: self.robot_radius,
            },
        }
    }

    pub fn dir(&self) -> &Path {
        self.file.parent().unwrap_or(Path::new("."))
    }

    pub fn world_path(&self) -> PathBuf {
        self.dir().join(&self.world)
    }

    pub fn model_paths(&self) -> Vec<PathBuf> {
        self.model_path.iter().map(|p| self.dir().join(p)).collect()
    }

    pub fn replies_path(&self) -> PathBuf {
        match &self.replies {
            Some(p) => self.dir().join(p),
            None => {
                let stem = self
                    .file
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("scenario");
                self.dir().join(format!("{stem}.replies.json"))
            }
        }
    }

    pub fn object(&self, name: &str) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.name == name)
    }

    /// A short id for keys and file names: the file stem.
    pub fn id(&self) -> String {
        self.file
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scenario")
            .to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, text: &str) -> PathBuf {
        std::fs::write(dir.join("w.sdf"), "<sdf><world name='w'></world></sdf>").unwrap();
        let p = dir.join("s.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    const OK: &str = r#"
name = "t"
world = "w.sdf"
role = "You are a robot."
start = [0, 0, 0.1]
goal = [1, 0, 0.1]
robot_radius = 0.2
planning_height = 0.1
expected = "solvable"
[[constraints]]
object = "hole"
instruction = "Do not fall into the hole."
"#;

    #[test]
    fn a_good_file_loads_with_defaults() {
        let d = tempfile::tempdir().unwrap();
        let s = Scenario::load(&write(d.path(), OK)).unwrap();
        assert_eq!((s.resolution, s.goal_tolerance), (0.05, 0.1));
        assert_eq!(
            s.body(None),
            Body::Cylinder {
                radius: 0.2,
                z_min: 0.01,
                z_max: 0.141
            }
        );
        assert_eq!(
            s.body(Some(BodyModel::Sphere)),
            Body::Sphere { radius: 0.2 }
        );
        assert_eq!(s.replies_path(), d.path().join("s.replies.json"));
    }

    #[test]
    fn mistakes_name_the_file_and_the_field() {
        let d = tempfile::tempdir().unwrap();
        let e = Scenario::load(&write(
            d.path(),
            &OK.replace("robot_radius = 0.2", "robot_radius = \"big\""),
        ))
        .unwrap_err()
        .0;
        assert!(e.contains("s.toml") && e.contains("robot_radius"), "{e}");
        let e = Scenario::load(&write(
            d.path(),
            &OK.replace("robot_radius = 0.2", "robot_radius = -1"),
        ))
        .unwrap_err()
        .0;
        assert!(e.contains("field `robot_radius`"), "{e}");
        let e = Scenario::load(&write(
            d.path(),
            &OK.replace("expected = \"solvable\"", "expected = \"maybe\""),
        ))
        .unwrap_err()
        .0;
        assert!(e.contains("expected") && e.contains("maybe"), "{e}");
        let e = Scenario::load(&write(
            d.path(),
            &OK.replace(
                "robot_radius = 0.2",
                "robot_radius = 0.2\nrobot_height = 0.005",
            ),
        ))
        .unwrap_err()
        .0;
        assert!(e.contains("field `robot_height`"), "{e}");
        let e = Scenario::load(&write(d.path(), &format!("{OK}\nspeed = 3\n")))
            .unwrap_err()
            .0;
        assert!(e.contains("speed"), "{e}");
        let e = Scenario::load(&write(d.path(), &OK.replace("w.sdf\"", "nope.sdf\"")))
            .unwrap_err()
            .0;
        assert!(e.contains("field `world`") && e.contains("nope.sdf"), "{e}");
        let e = Scenario::load(&write(
            d.path(),
            &OK.replace("object = \"hole\"", "object = \"Big Hole\""),
        ))
        .unwrap_err()
        .0;
        assert!(e.contains("constraints[0].object"), "{e}");
    }
}
