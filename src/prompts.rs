//! The paper's four-part prompt, rendered from template files and a scenario.

use std::path::{Path, PathBuf};

use stpr_planner::world::World;

use crate::scenario::{ConstraintSpec, Scenario};
use crate::InputError;

/// The templates, read from a directory (`prompts/` by default).
#[derive(Clone, Debug)]
pub struct Templates {
    pub system: String,
    pub environment: String,
    pub constraint: String,
    pub signature: String,
    pub repair: String,
    pub dir: PathBuf,
}

pub fn default_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("prompts")
}

impl Templates {
    pub fn load(dir: &Path) -> Result<Templates, InputError> {
        let read = |name: &str| {
            std::fs::read_to_string(dir.join(name)).map_err(|e| {
                InputError(format!("prompt template {}: {e}", dir.join(name).display()))
            })
        };
        Ok(Templates {
            system: read("system.txt")?,
            environment: read("environment.txt")?,
            constraint: read("constraint.txt")?,
            signature: read("signature.txt")?,
            repair: read("repair.txt")?,
            dir: dir.to_path_buf(),
        })
    }

    /// Fills `{{name}}` placeholders; an unknown one is an error naming the template.
    pub fn fill(
        &self,
        file: &str,
        template: &str,
        vars: &[(&str, String)],
    ) -> Result<String, InputError> {
        let mut out = String::new();
        let mut rest = template;
        while let Some(start) = rest.find("{{") {
            out.push_str(&rest[..start]);
            let after = &rest[start + 2..];
            let Some(end) = after.find("}}") else {
                return Err(InputError(format!(
                    "{}: unclosed '{{{{'",
                    self.dir.join(file).display()
                )));
            };
            let key = after[..end].trim();
            let Some((_, value)) = vars.iter().find(|(k, _)| *k == key) else {
                let known: Vec<&str> = vars.iter().map(|(k, _)| *k).collect();
                return Err(InputError(format!(
                    "{}: unknown placeholder {{{{{key}}}}} (this template knows: {})",
                    self.dir.join(file).display(),
                    known.join(", ")
                )));
            };
            out.push_str(value);
            rest = &after[end + 2..];
        }
        out.push_str(rest);
        Ok(out)
    }
}

/// The two messages of a first request.
#[derive(Clone, Debug, PartialEq)]
pub struct Prompt {
    pub object: String,
    pub system: String,
    pub user: String,
}

fn value(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn fmt_box(b: [f64; 6]) -> String {
    format!(
        "x {:.2}..{:.2}, y {:.2}..{:.2}, z {:.2}..{:.2}",
        b[0], b[1], b[2], b[3], b[4], b[5]
    )
}

/// The named things of the world: scenario objects and rooms, then world models
/// (collisions grouped by their model, under the world's root model).
pub fn environment_objects(s: &Scenario, world: &World) -> Vec<String> {
    let mut lines = Vec::new();
    for r in &s.rooms {
        let b = r.bounds;
        lines.push(format!(
            "- room '{}': x {:.2}..{:.2}, y {:.2}..{:.2}",
            r.name, b[0], b[1], b[2], b[3]
        ));
    }
    for o in &s.objects {
        let mut l = format!(
            "- {} at ({}, {}, {})",
            o.name, o.position[0], o.position[1], o.position[2]
        );
        if let Some(sz) = o.size {
            l.push_str(&format!(", size {} x {} x {}", sz[0], sz[1], sz[2]));
        }
        if !o.description.is_empty() {
            l.push_str(&format!(": {}", o.description));
        }
        lines.push(l);
    }
    // Group world collisions by model: "house::kitchen_table::link::c" -> kitchen_table.
    let mut groups: Vec<(String, stpr_planner::geometry::Aabb, usize)> = Vec::new();
    for c in &world.collisions {
        let parts: Vec<&str> = c.name.split("::").collect();
        let model = if parts.len() >= 4 {
            parts[parts.len() - 3]
        } else {
            parts[0]
        };
        let key = if model.starts_with("Wall") || model.contains("wall") {
            "walls".to_owned()
        } else {
            model.to_owned()
        };
        match groups.iter_mut().find(|g| g.0 == key) {
            Some(g) => {
                g.1 = g.1.union(&c.aabb);
                g.2 += 1;
            }
            None => groups.push((key, c.aabb, 1)),
        }
    }
    for (name, b, n) in groups {
        if name == "walls" {
            lines.push(format!(
                "- walls ({n} boxes) spanning {}",
                fmt_box(b.bounds())
            ));
        } else {
            lines.push(format!("- {name}: extent {}", fmt_box(b.bounds())));
        }
    }
    lines
}

pub fn render(
    t: &Templates,
    s: &Scenario,
    world: &World,
    c: &ConstraintSpec,
) -> Result<Prompt, InputError> {
    let system = t.fill("system.txt", &t.system, &[("role", s.role.clone())])?;
    let facts = if s.facts.is_empty() {
        String::new()
    } else {
        format!(
            "Facts:\n{}",
            s.facts
                .iter()
                .map(|f| format!("- {f}"))
                .collect::<Vec<_>>()
                .join("\n")
        )
    };
    let environment = t.fill(
        "environment.txt",
        &t.environment,
        &[
            ("world", world.name.clone()),
            ("objects", environment_objects(s, world).join("\n")),
            ("facts", facts),
            ("object", c.object.clone()),
        ],
    )?;
    let mut params = Vec::new();
    if let Some(o) = s.object(&c.object) {
        params.push(format!("x={}", o.position[0]));
        params.push(format!("y={}", o.position[1]));
        params.push(format!("z={}", o.position[2]));
        for (k, v) in &o.params {
            params.push(format!("{k} = {}", value(v)));
        }
    }
    for (k, v) in &c.params {
        params.push(format!("{k} = {}", value(v)));
    }
    let constraint = t.fill(
        "constraint.txt",
        &t.constraint,
        &[
            ("object", c.object.clone()),
            (
                "params",
                if params.is_empty() {
                    "(none)".into()
                } else {
                    params.join("\n")
                },
            ),
            ("instruction", c.instruction.clone()),
        ],
    )?;
    let signature = t.fill(
        "signature.txt",
        &t.signature,
        &[("object", c.object.clone())],
    )?;
    Ok(Prompt {
        object: c.object.clone(),
        system: system.trim_end().to_owned(),
        user: format!(
            "{}\n\n{}\n\n{}",
            environment.trim_end(),
            constraint.trim_end(),
            signature.trim_end()
        ),
    })
}

pub fn repair_message(t: &Templates, error: &str) -> Result<String, InputError> {
    Ok(
        t.fill("repair.txt", &t.repair, &[("error", error.to_owned())])?
            .trim_end()
            .to_owned(),
    )
}
