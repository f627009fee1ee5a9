//! Mesh files as Gazebo reads them: COLLADA (our parser, see [`super::collada`]), STL
//! (ASCII or binary) and Wavefront OBJ (through mesh-loader).

use std::path::Path;

use crate::geometry::Point;
use crate::world::collada::{read_collada, RawMesh};

/// Reads a mesh file by its extension (case-insensitive). Errors name the file and why.
pub fn read_mesh(path: &Path) -> Result<RawMesh, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "dae" => read_collada(path),
        "stl" | "obj" => {
            let loader = mesh_loader::Loader::default();
            let scene = if ext == "stl" {
                loader.load_stl(path)
            } else {
                loader.load_obj(path)
            }
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            let mut out = RawMesh::default();
            for m in scene.meshes {
                let base = out.vertices.len() as u32;
                out.vertices.extend(
                    m.vertices
                        .iter()
                        .map(|v| Point::new(v[0] as f64, v[1] as f64, v[2] as f64)),
                );
                out.triangles
                    .extend(m.faces.iter().map(|f| f.map(|i| i + base)));
            }
            if out.triangles.is_empty() {
                return Err(format!("{}: no triangles in the file", path.display()));
            }
            Ok(out)
        }
        other => Err(format!(
            "{}: mesh format '.{other}' is not supported (COLLADA .dae, STL and OBJ are)",
            path.display()
        )),
    }
}
