//! Gazebo SDF (1.6-1.8) worlds: every `<collision>` with its world pose and geometry.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use serde::Serialize;

use crate::body::Body;
use crate::geometry::{pose_xyz_rpy, Aabb, Point, Pose, Vector};
use crate::shape::Shape;
use crate::statics::Statics;
use crate::world::mesh_file;

/// One collision element of the world.
#[derive(Clone, Debug, Serialize)]
pub struct Collision {
    /// `model::nested_model::link::collision`, as Gazebo scopes names.
    pub name: String,
    /// The geometry, in world coordinates.
    pub shape: Shape,
    /// World-frame bounding box.
    pub aabb: Aabb,
}

/// Everything collidable in a world file, and what could not be read.
#[derive(Clone, Debug, Default, Serialize)]
pub struct World {
    /// The `<world>` (or `<model>`) name.
    pub name: String,
    /// Every collision element read.
    pub collisions: Vec<Collision>,
    /// Things skipped, each naming the element and why (unresolvable includes,
    /// unreadable meshes, planes, unknown geometry).
    pub warnings: Vec<String>,
    /// Every file the world was read from and every directory a name was looked up
    /// in (the model path included), for a cache that must notice a change.
    #[serde(skip)]
    pub sources: Vec<PathBuf>,
    /// The collisions prepared for a body ([`World::statics`]), shared by clones.
    #[serde(skip)]
    prepared: Arc<Mutex<Vec<Prepared>>>,
}

/// One preparation of the collisions: for this body, height and collision count.
#[derive(Debug)]
struct Prepared {
    body: Body,
    height: f64,
    collisions: usize,
    statics: Arc<Statics>,
}

/// Preparations kept per world (a planner asks for one or two bodies).
const PREPARED_KEPT: usize = 4;

impl World {
    /// The collisions prepared for `body` at `height` (footprints cut to the band, a
    /// spatial index): made on first use and kept, since planning again in the same
    /// world is the common case. Made again when the collisions were added to since.
    pub fn statics(&self, body: Body, height: f64) -> Arc<Statics> {
        let mut kept = self.prepared.lock().unwrap_or_else(|e| e.into_inner());
        let n = self.collisions.len();
        if let Some(p) = kept
            .iter()
            .find(|p| p.body == body && p.height.to_bits() == height.to_bits() && p.collisions == n)
        {
            return p.statics.clone();
        }
        let shapes: Vec<(String, Shape)> = self
            .collisions
            .iter()
            .map(|c| (c.name.clone(), c.shape.clone()))
            .collect();
        let statics = Arc::new(Statics::new(&shapes, body, height));
        if kept.len() >= PREPARED_KEPT {
            kept.remove(0);
        }
        kept.push(Prepared {
            body,
            height,
            collisions: n,
            statics: statics.clone(),
        });
        statics
    }

    /// The box holding every collision.
    pub fn bounds(&self) -> Option<Aabb> {
        self.collisions
            .iter()
            .map(|c| c.aabb)
            .reduce(|a, b| a.union(&b))
    }

    /// How many collisions have this geometry kind (see [`Shape::kind`]).
    pub fn count(&self, kind: &str) -> usize {
        self.collisions
            .iter()
            .filter(|c| c.shape.kind() == kind)
            .count()
    }
}

/// A world file that cannot be used, with the file and the reason.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("cannot read world file {path}: {source}")]
    /// The file could not be read.
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    #[error("{path}: not valid XML: {message}")]
    /// The file is not well-formed XML.
    Xml {
        /// The file.
        path: PathBuf,
        /// The parser's message, with the position.
        message: String,
    },
    #[error("{path}: {message}")]
    /// The file is XML but not a usable SDF world or model.
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the element.
        message: String,
    },
}

/// Where `model://NAME` URIs are looked up, in order (as `GAZEBO_MODEL_PATH` does).
#[derive(Clone, Debug, Default)]
pub struct ModelPath(pub Vec<PathBuf>);

impl ModelPath {
    /// `extra` first, then `$GAZEBO_MODEL_PATH`, then `models/` beside and above the file.
    pub fn for_file(file: &Path, extra: &[PathBuf]) -> ModelPath {
        let mut dirs: Vec<PathBuf> = extra.to_vec();
        if let Some(env) = std::env::var_os("GAZEBO_MODEL_PATH") {
            dirs.extend(std::env::split_paths(&env));
        }
        if let Some(dir) = file.parent() {
            dirs.push(dir.join("models"));
            dirs.push(dir.join("../models"));
        }
        ModelPath(dirs)
    }

    fn resolve(&self, uri: &str, base: &Path) -> Option<PathBuf> {
        if let Some(rest) = uri.strip_prefix("model://") {
            return self.0.iter().map(|d| d.join(rest)).find(|p| p.exists());
        }
        if let Some(rest) = uri.strip_prefix("file://") {
            let p = PathBuf::from(rest);
            return p.exists().then_some(p);
        }
        if uri.contains("://") {
            return None;
        }
        let p = base.join(uri);
        p.exists().then_some(p)
    }
}

/// Loads a world (or a bare model) file.
pub fn load_world(path: &Path, model_path: &ModelPath) -> Result<World, WorldError> {
    let text = std::fs::read_to_string(path).map_err(|e| WorldError::Read {
        path: path.to_owned(),
        source: e,
    })?;
    let doc = roxmltree::Document::parse(&text).map_err(|e| WorldError::Xml {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    let root = doc.root_element();
    if !root.has_tag_name("sdf") {
        return Err(WorldError::Invalid {
            path: path.to_owned(),
            message: format!(
                "the root element is <{}>, not <sdf>",
                root.tag_name().name()
            ),
        });
    }
    let mut world = World::default();
    world.sources.push(path.to_owned());
    world.sources.extend(model_path.0.iter().cloned());
    let mut loader = Loader {
        model_path,
        world: &mut world,
        depth: 0,
        meshes: Default::default(),
    };
    let base = path.parent().unwrap_or(Path::new("."));
    if let Some(w) = child(root, "world") {
        loader.world.name = w.attribute("name").unwrap_or("world").to_owned();
        loader.children(w, &Pose::identity(), "", base, path)?;
    } else if let Some(m) = child(root, "model") {
        loader.world.name = m.attribute("name").unwrap_or("model").to_owned();
        loader.model(m, &Pose::identity(), "", None, base, path)?;
    } else {
        return Err(WorldError::Invalid {
            path: path.to_owned(),
            message: "<sdf> holds neither a <world> nor a <model>".into(),
        });
    }
    Ok(world)
}

fn child<'a>(n: roxmltree::Node<'a, 'a>, tag: &str) -> Option<roxmltree::Node<'a, 'a>> {
    n.children().find(|c| c.has_tag_name(tag))
}

fn text_of<'a>(n: roxmltree::Node<'a, 'a>, tag: &str) -> Option<&'a str> {
    child(n, tag).and_then(|c| c.text()).map(str::trim)
}

fn numbers(s: &str, what: &str, file: &Path) -> Result<Vec<f64>, WorldError> {
    s.split_ascii_whitespace()
        .map(|t| {
            t.parse::<f64>().map_err(|_| WorldError::Invalid {
                path: file.to_owned(),
                message: format!("{what}: '{t}' is not a number"),
            })
        })
        .collect()
}

/// The element's own `<pose>` (identity when absent).
fn local_pose(n: roxmltree::Node, scope: &str, file: &Path) -> Result<Pose, WorldError> {
    let Some(p) = child(n, "pose") else {
        return Ok(Pose::identity());
    };
    let v = numbers(p.text().unwrap_or(""), &format!("<pose> of {scope}"), file)?;
    match v.len() {
        6 => Ok(pose_xyz_rpy(v[0], v[1], v[2], v[3], v[4], v[5])),
        0 => Ok(Pose::identity()),
        n => Err(WorldError::Invalid {
            path: file.to_owned(),
            message: format!("<pose> of {scope} has {n} numbers, not 6 (x y z roll pitch yaw)"),
        }),
    }
}

struct Loader<'a> {
    model_path: &'a ModelPath,
    world: &'a mut World,
    depth: usize,
    /// Mesh files read so far in this load: a world places one mesh many times (the
    /// TurtleBot3 house's two trash cans are 80% of its mesh bytes).
    meshes: std::collections::HashMap<PathBuf, Result<crate::world::collada::RawMesh, String>>,
}

impl Loader<'_> {
    fn children(
        &mut self,
        n: roxmltree::Node,
        pose: &Pose,
        scope: &str,
        base: &Path,
        file: &Path,
    ) -> Result<(), WorldError> {
        for c in n.children().filter(|c| c.is_element()) {
            match c.tag_name().name() {
                "model" => self.model(c, pose, scope, None, base, file)?,
                "include" => self.include(c, pose, scope, base, file)?,
                _ => {}
            }
        }
        Ok(())
    }

    fn include(
        &mut self,
        inc: roxmltree::Node,
        parent: &Pose,
        scope: &str,
        base: &Path,
        file: &Path,
    ) -> Result<(), WorldError> {
        let uri = text_of(inc, "uri").unwrap_or("");
        let Some(dir) = self.model_path.resolve(uri, base) else {
            if uri.contains("://") && !uri.starts_with("model://") && !uri.starts_with("file://") {
                self.world.warnings.push(format!(
                    "{}: <include> of '{uri}' skipped: a remote URI (stpr reads worlds offline)",
                    file.display()
                ));
                return Ok(());
            }
            self.world.warnings.push(format!(
                "{}: <include> of '{uri}' skipped: not found in the model path ({})",
                file.display(),
                self.model_path
                    .0
                    .iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join(":")
            ));
            return Ok(());
        };
        if self.depth > 32 {
            return Err(WorldError::Invalid {
                path: file.to_owned(),
                message: format!("includes nest more than 32 deep at '{uri}' (a cycle?)"),
            });
        }
        let sdf_file = model_sdf_file(&dir);
        let sources = &mut self.world.sources;
        sources.extend([dir.clone(), dir.join("model.config"), sdf_file.clone()]);
        let text = std::fs::read_to_string(&sdf_file).map_err(|e| WorldError::Read {
            path: sdf_file.clone(),
            source: e,
        })?;
        let doc = roxmltree::Document::parse(&text).map_err(|e| WorldError::Xml {
            path: sdf_file.clone(),
            message: e.to_string(),
        })?;
        let Some(model) = child(doc.root_element(), "model") else {
            self.world.warnings.push(format!(
                "{}: no <model> inside, include skipped",
                sdf_file.display()
            ));
            return Ok(());
        };
        // The include's <pose> and <name> replace the included model's own.
        let pose_override = match child(inc, "pose") {
            Some(_) => Some(parent * local_pose(inc, uri, file)?),
            None => None,
        };
        let name = text_of(inc, "name").map(str::to_owned);
        self.depth += 1;
        let r = self.model_named(model, parent, scope, name, pose_override, &dir, &sdf_file);
        self.depth -= 1;
        r
    }

    fn model(
        &mut self,
        m: roxmltree::Node,
        parent: &Pose,
        scope: &str,
        name: Option<String>,
        base: &Path,
        file: &Path,
    ) -> Result<(), WorldError> {
        self.model_named(m, parent, scope, name, None, base, file)
    }

    #[allow(clippy::too_many_arguments)]
    fn model_named(
        &mut self,
        m: roxmltree::Node,
        parent: &Pose,
        scope: &str,
        name: Option<String>,
        pose_override: Option<Pose>,
        base: &Path,
        file: &Path,
    ) -> Result<(), WorldError> {
        let name = name.unwrap_or_else(|| m.attribute("name").unwrap_or("model").to_owned());
        let scope = if scope.is_empty() {
            name
        } else {
            format!("{scope}::{name}")
        };
        let pose = match pose_override {
            Some(p) => p,
            None => parent * local_pose(m, &scope, file)?,
        };
        for link in m.children().filter(|c| c.has_tag_name("link")) {
            let lname = format!("{scope}::{}", link.attribute("name").unwrap_or("link"));
            let lpose = pose * local_pose(link, &lname, file)?;
            for col in link.children().filter(|c| c.has_tag_name("collision")) {
                let cname = format!("{lname}::{}", col.attribute("name").unwrap_or("collision"));
                let cpose = lpose * local_pose(col, &cname, file)?;
                if let Some(geom) = child(col, "geometry") {
                    self.geometry(geom, &cpose, &cname, base, file)?;
                }
            }
        }
        self.children(m, &pose, &scope, base, file)
    }

    fn geometry(
        &mut self,
        g: roxmltree::Node,
        pose: &Pose,
        name: &str,
        base: &Path,
        file: &Path,
    ) -> Result<(), WorldError> {
        let Some(shape) = g.children().find(|c| c.is_element()) else {
            self.world
                .warnings
                .push(format!("{name}: empty <geometry>"));
            return Ok(());
        };
        let num = |tag: &str| -> Result<f64, WorldError> {
            let t = text_of(shape, tag).ok_or_else(|| WorldError::Invalid {
                path: file.to_owned(),
                message: format!("{name}: <{}> has no <{tag}>", shape.tag_name().name()),
            })?;
            let v = numbers(t, &format!("<{tag}> of {name}"), file)?;
            v.first().copied().ok_or_else(|| WorldError::Invalid {
                path: file.to_owned(),
                message: format!("{name}: <{tag}> is empty"),
            })
        };
        let shape = match shape.tag_name().name() {
            "box" => {
                let v = numbers(
                    text_of(shape, "size").unwrap_or(""),
                    &format!("<size> of {name}"),
                    file,
                )?;
                if v.len() != 3 {
                    return Err(WorldError::Invalid {
                        path: file.to_owned(),
                        message: format!("{name}: box <size> needs 3 numbers, has {}", v.len()),
                    });
                }
                Shape::Box {
                    pose: *pose,
                    size: Vector::new(v[0], v[1], v[2]),
                }
            }
            "cylinder" => Shape::Cylinder {
                pose: *pose,
                radius: num("radius")?,
                length: num("length")?,
            },
            "sphere" => Shape::Sphere {
                center: Point::from(pose.translation.vector),
                radius: num("radius")?,
            },
            "mesh" => {
                let uri = text_of(shape, "uri").unwrap_or("");
                let scale = match text_of(shape, "scale") {
                    Some(s) => {
                        let v = numbers(s, &format!("<scale> of {name}"), file)?;
                        if v.len() == 3 {
                            Vector::new(v[0], v[1], v[2])
                        } else {
                            Vector::repeat(1.0)
                        }
                    }
                    None => Vector::repeat(1.0),
                };
                let Some(mesh_file) = self.model_path.resolve(uri, base) else {
                    self.world.warnings.push(format!(
                        "{name}: mesh '{uri}' not found in the model path; skipped"
                    ));
                    return Ok(());
                };
                let sources = &mut self.world.sources;
                let read = self.meshes.entry(mesh_file.clone()).or_insert_with(|| {
                    sources.push(mesh_file.clone());
                    mesh_file::read_mesh(&mesh_file)
                });
                let built = read.as_ref().map_err(Clone::clone).and_then(|raw| {
                    let world: Vec<Point> = raw
                        .vertices
                        .iter()
                        .map(|v| pose * Point::from(v.coords.component_mul(&scale)))
                        .collect();
                    Shape::mesh(world, raw.triangles.clone())
                        .map_err(|e| format!("{}: {e}", mesh_file.display()))
                });
                match built {
                    Ok(shape) => shape,
                    Err(e) => {
                        self.world
                            .warnings
                            .push(format!("{name}: mesh '{uri}' unreadable ({e}); skipped"));
                        return Ok(());
                    }
                }
            }
            "plane" => {
                self.world.warnings.push(format!(
                    "{name}: <plane> skipped (a ground plane does not block a ground robot)"
                ));
                return Ok(());
            }
            other => {
                self.world.warnings.push(format!(
                    "{name}: geometry <{other}> is not supported; skipped"
                ));
                return Ok(());
            }
        };
        let aabb = shape.aabb();
        self.world.collisions.push(Collision {
            name: name.to_owned(),
            shape,
            aabb,
        });
        Ok(())
    }
}

/// `model.config`'s `<sdf>` names the file (the highest version listed); else model.sdf.
fn model_sdf_file(dir: &Path) -> PathBuf {
    if dir.is_file() {
        return dir.to_owned();
    }
    let config = dir.join("model.config");
    if let Ok(text) = std::fs::read_to_string(&config) {
        if let Ok(doc) = roxmltree::Document::parse(&text) {
            let best = doc
                .descendants()
                .filter(|n| n.has_tag_name("sdf"))
                .filter_map(|n| {
                    let v = n.attribute("version").unwrap_or("0");
                    let key: Vec<u32> = v.split('.').filter_map(|x| x.parse().ok()).collect();
                    n.text().map(|t| (key, t.trim().to_owned()))
                })
                .max_by(|a, b| a.0.cmp(&b.0));
            if let Some((_, f)) = best {
                return dir.join(f);
            }
        }
    }
    dir.join("model.sdf")
}
