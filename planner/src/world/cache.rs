//! Worlds kept in memory between loads: a process that plans again and again in the
//! same house (`stpr eval`, the demo, a robot's planning service) reads its meshes and
//! builds their hierarchies once, not per plan.
//!
//! A kept world is handed out again only while every file it was read from, and every
//! directory a name in it was looked up in, has the same length and modification time
//! as when it was read (a directory's time changes when an entry is added or removed,
//! so a model that now resolves elsewhere reloads too). A change that keeps both
//! within the clock's granularity would go unnoticed; `load_world` always reads afresh.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::SystemTime;

use super::sdf::{load_world, ModelPath, World, WorldError};

/// Worlds kept at most (the oldest goes first).
const KEPT: usize = 4;

/// What a source looked like: `None` when it did not exist.
type Stamp = Option<(u64, Option<SystemTime>)>;

struct Kept {
    path: PathBuf,
    model_path: Vec<PathBuf>,
    stamps: Vec<(PathBuf, Stamp)>,
    world: World,
}

static KEPT_WORLDS: Mutex<Vec<Kept>> = Mutex::new(Vec::new());

fn stamp(p: &Path) -> Stamp {
    std::fs::metadata(p)
        .ok()
        .map(|m| (m.len(), m.modified().ok()))
}

/// [`load_world`], from memory when the same world was loaded before and none of its
/// sources changed since (see the module docs). The world handed out is a clone
/// sharing the meshes and the preparations for bodies ([`World::statics`]).
pub fn load_world_cached(path: &Path, model_path: &ModelPath) -> Result<World, WorldError> {
    {
        let kept = KEPT_WORLDS.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(k) = kept
            .iter()
            .find(|k| k.path == path && k.model_path == model_path.0)
        {
            if k.stamps.iter().all(|(p, s)| stamp(p) == *s) {
                return Ok(k.world.clone());
            }
        }
    }
    // Stamped after reading (the sources are known only then): a change made while
    // the world is being read can go unnoticed, one made after it cannot.
    let world = load_world(path, model_path)?;
    let stamps: Vec<(PathBuf, Stamp)> = world
        .sources
        .iter()
        .map(|p| (p.clone(), stamp(p)))
        .collect();
    let mut kept = KEPT_WORLDS.lock().unwrap_or_else(|e| e.into_inner());
    kept.retain(|k| !(k.path == path && k.model_path == model_path.0));
    if kept.len() >= KEPT {
        kept.remove(0);
    }
    kept.push(Kept {
        path: path.to_owned(),
        model_path: model_path.0.clone(),
        stamps,
        world: world.clone(),
    });
    Ok(world)
}

/// Drops every kept world (the next load of each reads its files again).
pub fn forget_kept_worlds() {
    KEPT_WORLDS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clear();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn box_world(size: f64) -> String {
        format!(
            r#"<sdf version="1.6"><world name="w"><model name="m"><static>true</static>
            <link name="l"><collision name="c"><geometry><box><size>{size} 1 1</size></box>
            </geometry></collision></link></model></world></sdf>"#
        )
    }

    #[test]
    fn a_kept_world_is_read_again_when_its_file_changes() {
        let dir = std::env::temp_dir().join(format!("stpr-world-cache-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("w.world");
        std::fs::write(&file, box_world(2.0)).unwrap();
        let mp = ModelPath(vec![]);
        let width = |w: &World| {
            let b = w.bounds().unwrap();
            b.max.x - b.min.x
        };
        let a = load_world_cached(&file, &mp).unwrap();
        assert_eq!(width(&a), 2.0);
        // Kept: the same meshes and preparations are shared.
        let b = load_world_cached(&file, &mp).unwrap();
        assert!(std::sync::Arc::ptr_eq(
            &a.statics(crate::body::Body::Sphere { radius: 0.1 }, 0.1),
            &b.statics(crate::body::Body::Sphere { radius: 0.1 }, 0.1)
        ));
        // A new length is a change.
        std::fs::write(&file, box_world(30.0)).unwrap();
        assert_eq!(width(&load_world_cached(&file, &mp).unwrap()), 30.0);
        // A file that went away is an error, not the kept world.
        std::fs::remove_file(&file).unwrap();
        assert!(load_world_cached(&file, &mp).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
