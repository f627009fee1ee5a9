//! The bounding box of a COLLADA (.dae) mesh: every vertex of every instanced geometry,
//! through the node transforms of the visual scene, in metres (`<unit meter>`), Z up.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix4, Rotation3, Unit};

use crate::geometry::{Aabb, Point, Vector};

/// The mesh's box in its own (model) frame, before the SDF `<scale>` and pose.
pub fn mesh_bounds(path: &Path) -> Result<Aabb, String> {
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

    let geometries = geometry_vertices(&doc);
    if geometries.is_empty() {
        return Err(format!("{}: no mesh vertices found", path.display()));
    }
    let mut points: Vec<Point> = Vec::new();
    let scenes: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("visual_scene"))
        .collect();
    let mut instanced = false;
    for scene in scenes {
        for node in scene.children().filter(|n| n.has_tag_name("node")) {
            walk(node, &root_tf, &geometries, &mut points, &mut instanced);
        }
    }
    if !instanced {
        // No scene graph: take the geometries as they are.
        for verts in geometries.values() {
            points.extend(
                verts
                    .iter()
                    .map(|v| Point::from((root_tf * v.to_homogeneous()).xyz())),
            );
        }
    }
    Aabb::from_points(points.iter())
        .ok_or_else(|| format!("{}: the scene instances no vertices", path.display()))
}

fn child<'a>(n: roxmltree::Node<'a, 'a>, tag: &str) -> Option<roxmltree::Node<'a, 'a>> {
    n.children().find(|c| c.has_tag_name(tag))
}

fn floats(s: &str) -> Vec<f64> {
    s.split_ascii_whitespace()
        .filter_map(|t| t.parse::<f64>().ok())
        .collect()
}

/// geometry id -> positions.
fn geometry_vertices(doc: &roxmltree::Document) -> HashMap<String, Vec<Point>> {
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
        let pts: Vec<Point> = values
            .chunks_exact(stride)
            .map(|c| Point::new(c[0], c[1], c[2]))
            .collect();
        out.insert(id.to_owned(), pts);
    }
    out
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
    geometries: &HashMap<String, Vec<Point>>,
    out: &mut Vec<Point>,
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
        if let Some(verts) = geometries.get(url.trim_start_matches('#')) {
            *instanced = true;
            out.extend(
                verts
                    .iter()
                    .map(|v| Point::from((tf * v.to_homogeneous()).xyz())),
            );
        }
    }
    for c in node.children().filter(|c| c.has_tag_name("node")) {
        walk(c, &tf, geometries, out, instanced);
    }
}
