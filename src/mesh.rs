//! The vertices of a mesh file (STL, binary or ASCII, and Wavefront OBJ), for the convex
//! hulls that stand for URDF `<mesh>` collision elements.
use std::path::Path;

use crate::error::{Error, Result};

/// The vertices (m, times `scale` per axis) of the mesh in `path`.
pub fn vertices(path: &Path, scale: [f64; 3]) -> Result<Vec<[f64; 3]>> {
    let name = path.display().to_string();
    let lower = name.to_ascii_lowercase();
    let fail = |m: String| Error::invalid("urdf", format!("mesh '{name}': {m}"));
    let raw: Vec<[f64; 3]> = if lower.ends_with(".stl") {
        let mut f = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
        let mesh =
            stl_io::read_stl(&mut f).map_err(|e| fail(format!("not a readable STL file: {e}")))?;
        mesh.vertices
            .iter()
            .map(|v| [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])])
            .collect()
    } else if lower.ends_with(".obj") {
        let (models, _) = tobj::load_obj(path, &tobj::LoadOptions::default())
            .map_err(|e| fail(format!("not a readable OBJ file: {e}")))?;
        models
            .iter()
            .flat_map(|m| m.mesh.positions.chunks_exact(3))
            .map(|p| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])])
            .collect()
    } else {
        return Err(fail(
            "only STL and OBJ meshes can be read (convert it, or give the link a primitive shape)"
                .into(),
        ));
    };
    if raw.iter().any(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(fail("has a vertex that is not finite".into()));
    }
    Ok(raw
        .into_iter()
        .map(|p| [p[0] * scale[0], p[1] * scale[1], p[2] * scale[2]])
        .collect())
}
