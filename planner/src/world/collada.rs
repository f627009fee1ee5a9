//! COLLADA (.dae) meshes: every triangle of every instanced geometry, through the node
//! transforms of the visual scene, in metres (`<unit meter>`), Z up.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix4, Rotation3, Unit};

use crate::geometry::{Aabb, Point, Vector};

/// Triangles in the mesh's own (model) frame, before the SDF `<scale>` and pose.
#[derive(Clone, Debug, Default)]
pub struct RawMesh {
    /// Corner positions.
    pub vertices: Vec<Point>,
    /// Corner indices into `vertices`, three per triangle.
    pub triangles: Vec<[u32; 3]>,
}

/// The mesh's box in its own (model) frame, before the SDF `<scale>` and pose.
pub fn mesh_bounds(path: &Path) -> Result<Aabb, String> {
    let m = crate::world::mesh_file::read_mesh(path)?;
    Aabb::from_points(m.vertices.iter())
        .ok_or_else(|| format!("{}: the scene instances no vertices", path.display()))
}

/// Every instanced triangle of a COLLADA file, through the node transforms of the
/// visual scene, in metres (`<unit meter>`), Z up.
///
/// Reads `<triangles>`, `<polylist>`, `<polygons>` (fan-triangulated; the `<h>` holes of a `<ph>`
/// are ignored, which only adds area), `<tristrips>` and `<trifans>`. We keep our parser
/// rather than mesh-loader's: mesh-loader 0.1 ignores `<up_axis>`, and these FBX
/// exports need the unit and node matrices right.
pub fn read_collada(path: &Path) -> Result<RawMesh, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let doc = roxmltree::Document::parse(&text)
        .map_err(|e| format!("{}: not valid XML: {e}", path.display()))?;
    let root = doc.root_element();

    let unit = child(root, "asset")
        .and_then(|a| child(a, "unit"))
        .and_then(|u| u.attribute("meter"))
        .and_then(|m| m.trim().parse::<f64>().ok())
        .unwrap_or(1.0);
    let up = child(root, "asset")
        .and_then(|a| child(a, "up_axis"))
        .and_then(|u| u.text())
        .unwrap_or("Y_UP")
        .trim()
        .to_owned();
    // Gazebo turns Y-up (and X-up) files so that their up axis is world z.
    let to_z_up: Matrix4<f64> = match up.as_str() {
        "Z_UP" => Matrix4::identity(),
        "X_UP" => Rotation3::from_axis_angle(&Vector::y_axis(), -std::f64::consts::FRAC_PI_2)
            .to_homogeneous(),
        _ => Rotation3::from_axis_angle(&Vector::x_axis(), std::f64::consts::FRAC_PI_2)
            .to_homogeneous(),
    };
    let root_tf = Matrix4::new_scaling(unit) * to_z_up;

    let geometries = geometry_meshes(&doc, path)?;
    if geometries.is_empty() {
        return Err(format!("{}: no mesh geometry found", path.display()));
    }
    let mut out = RawMesh::default();
    let mut instanced = false;
    for scene in doc.descendants().filter(|n| n.has_tag_name("visual_scene")) {
        for node in scene.children().filter(|n| n.has_tag_name("node")) {
            walk(node, &root_tf, &geometries, &mut out, &mut instanced);
        }
    }
    if !instanced {
        // No scene graph: take the geometries as they are.
        for g in geometries.values() {
            append(&mut out, g, &root_tf);
        }
    }
    if out.triangles.is_empty() {
        return Err(format!(
            "{}: the scene instances no triangles",
            path.display()
        ));
    }
    Ok(out)
}

fn append(out: &mut RawMesh, g: &RawMesh, tf: &Matrix4<f64>) {
    let base = out.vertices.len() as u32;
    out.vertices.extend(
        g.vertices
            .iter()
            .map(|v| Point::from((tf * v.to_homogeneous()).xyz())),
    );
    out.triangles
        .extend(g.triangles.iter().map(|t| t.map(|i| i + base)));
}

fn child<'a>(n: roxmltree::Node<'a, 'a>, tag: &str) -> Option<roxmltree::Node<'a, 'a>> {
    n.children().find(|c| c.has_tag_name(tag))
}

fn floats(s: &str) -> Vec<f64> {
    s.split_ascii_whitespace()
        .filter_map(|t| t.parse::<f64>().ok())
        .collect()
}

/// geometry id -> its positions and triangles.
fn geometry_meshes(
    doc: &roxmltree::Document,
    path: &Path,
) -> Result<HashMap<String, RawMesh>, String> {
    let mut out = HashMap::new();
    for geom in doc.descendants().filter(|n| n.has_tag_name("geometry")) {
        let Some(id) = geom.attribute("id") else {
            continue;
        };
        let Some(mesh) = child(geom, "mesh") else {
            continue;
        };
        // <vertices><input semantic="POSITION" source="#..."/> names the position source.
        let source_id = child(mesh, "vertices")
            .and_then(|v| {
                v.children().find(|i| {
                    i.has_tag_name("input") && i.attribute("semantic") == Some("POSITION")
                })
            })
            .and_then(|i| i.attribute("source"))
            .map(|s| s.trim_start_matches('#').to_owned());
        let Some(source_id) = source_id else { continue };
        let Some(source) = mesh
            .children()
            .find(|s| s.has_tag_name("source") && s.attribute("id") == Some(source_id.as_str()))
        else {
            continue;
        };
        let stride = source
            .descendants()
            .find(|a| a.has_tag_name("accessor"))
            .and_then(|a| a.attribute("stride"))
            .and_then(|s| s.parse::<usize>().ok())
            .unwrap_or(3)
            .max(3);
        let values = child(source, "float_array")
            .and_then(|f| f.text())
            .map(floats)
            .unwrap_or_default();
        let vertices: Vec<Point> = values
            .chunks_exact(stride)
            .map(|c| Point::new(c[0], c[1], c[2]))
            .collect();
        let mut triangles = Vec::new();
        for prim in mesh.children().filter(|c| c.is_element()) {
            let kind = prim.tag_name().name();
            if !matches!(
                kind,
                "triangles" | "polylist" | "polygons" | "tristrips" | "trifans"
            ) {
                continue;
            }
            // Each corner is one index per input; the VERTEX input's offset picks ours.
            let inputs: Vec<_> = prim
                .children()
                .filter(|c| c.has_tag_name("input"))
                .collect();
            let width = inputs
                .iter()
                .filter_map(|i| i.attribute("offset")?.parse::<usize>().ok())
                .max()
                .map_or(1, |m| m + 1);
            let Some(vertex_offset) = inputs
                .iter()
                .find(|i| i.attribute("semantic") == Some("VERTEX"))
                .and_then(|i| i.attribute("offset")?.parse::<usize>().ok())
            else {
                return Err(format!(
                    "{}: geometry '{id}': <{kind}> has no VERTEX input",
                    path.display()
                ));
            };
            let corners = |p: roxmltree::Node| -> Vec<u32> {
                p.text()
                    .unwrap_or("")
                    .split_ascii_whitespace()
                    .filter_map(|t| t.parse::<u32>().ok())
                    .collect::<Vec<_>>()
                    .chunks_exact(width)
                    .map(|c| c[vertex_offset])
                    .collect()
            };
            let ps: Vec<Vec<u32>> = prim
                .descendants()
                .filter(|c| c.has_tag_name("p"))
                .map(corners)
                .collect();
            let start = triangles.len();
            match kind {
                "triangles" => {
                    for p in &ps {
                        triangles.extend(p.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
                    }
                }
                "polylist" => {
                    let counts: Vec<usize> = child(prim, "vcount")
                        .and_then(|v| v.text())
                        .unwrap_or("")
                        .split_ascii_whitespace()
                        .filter_map(|t| t.parse().ok())
                        .collect();
                    let all: Vec<u32> = ps.concat();
                    let mut at = 0;
                    for n in counts {
                        if at + n > all.len() {
                            return Err(format!(
                                "{}: geometry '{id}': <vcount> asks for more corners than <p> has",
                                path.display()
                            ));
                        }
                        fan(&all[at..at + n], &mut triangles);
                        at += n;
                    }
                }
                "polygons" | "trifans" => {
                    for p in &ps {
                        fan(p, &mut triangles);
                    }
                }
                _ => {
                    for p in &ps {
                        for i in 2..p.len() {
                            // Every other strip triangle flips to keep one winding.
                            triangles.push(if i % 2 == 0 {
                                [p[i - 2], p[i - 1], p[i]]
                            } else {
                                [p[i - 1], p[i - 2], p[i]]
                            });
                        }
                    }
                }
            }
            if let Some(t) = triangles[start..]
                .iter()
                .find(|t| t.iter().any(|&i| i as usize >= vertices.len()))
            {
                return Err(format!(
                    "{}: geometry '{id}': <{kind}> index {} is past its {} positions",
                    path.display(),
                    t.iter().max().unwrap(),
                    vertices.len()
                ));
            }
        }
        out.insert(
            id.to_owned(),
            RawMesh {
                vertices,
                triangles,
            },
        );
    }
    Ok(out)
}

fn fan(poly: &[u32], out: &mut Vec<[u32; 3]>) {
    for i in 2..poly.len() {
        out.push([poly[0], poly[i - 1], poly[i]]);
    }
}

fn node_transform(node: roxmltree::Node) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    // Transform elements apply in document order (each post-multiplied).
    for t in node.children().filter(|c| c.is_element()) {
        let v = t.text().map(floats).unwrap_or_default();
        let step = match t.tag_name().name() {
            "matrix" if v.len() == 16 => Matrix4::from_row_slice(&v),
            "translate" if v.len() == 3 => Matrix4::new_translation(&Vector::new(v[0], v[1], v[2])),
            "scale" if v.len() == 3 => {
                Matrix4::new_nonuniform_scaling(&Vector::new(v[0], v[1], v[2]))
            }
            "rotate" if v.len() == 4 => {
                let axis = Vector::new(v[0], v[1], v[2]);
                if axis.norm() == 0.0 {
                    continue;
                }
                Rotation3::from_axis_angle(&Unit::new_normalize(axis), v[3].to_radians())
                    .to_homogeneous()
            }
            _ => continue,
        };
        m *= step;
    }
    m
}

fn walk(
    node: roxmltree::Node,
    parent: &Matrix4<f64>,
    geometries: &HashMap<String, RawMesh>,
    out: &mut RawMesh,
    instanced: &mut bool,
) {
    let tf = parent * node_transform(node);
    for inst in node
        .children()
        .filter(|c| c.has_tag_name("instance_geometry"))
    {
        let Some(url) = inst.attribute("url") else {
            continue;
        };
        if let Some(g) = geometries.get(url.trim_start_matches('#')) {
            *instanced = true;
            append(out, g, &tf);
        }
    }
    for c in node.children().filter(|c| c.has_tag_name("node")) {
        walk(c, &tf, geometries, out, instanced);
    }
}
