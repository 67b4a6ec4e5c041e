//! Loading STL and OBJ meshes named by a cell file, and rejecting the ones physics cannot use.
//!
//! The twin treats a mesh as a solid: a mesh with holes in its surface or with zero-area triangles gives contacts
//! that are wrong in ways that look like physics, so both are input errors here rather than surprises later.

use std::collections::HashMap;
use std::io::Cursor;

use nalgebra::Point3;

use super::model::Mesh;

/// Why a mesh cannot be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum MeshProblem {
    Empty,
    UnknownFormat,
    Unreadable(String),
    TooFewTriangles(usize),
    Degenerate { triangle: usize },
    Unclosed { edges: usize },
}

impl std::fmt::Display for MeshProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MeshProblem::Empty => write!(f, "the mesh file is empty"),
            MeshProblem::UnknownFormat => write!(f, "a mesh must be an .stl or .obj file"),
            MeshProblem::Unreadable(why) => write!(f, "cannot read the mesh: {why}"),
            MeshProblem::TooFewTriangles(n) => {
                write!(f, "a closed solid needs at least 4 triangles, the mesh has {n}")
            }
            MeshProblem::Degenerate { triangle } => {
                write!(f, "triangle {triangle} is degenerate (zero area or a repeated vertex)")
            }
            MeshProblem::Unclosed { edges } => {
                write!(f, "the mesh is not closed: {edges} edge(s) do not border exactly two triangles")
            }
        }
    }
}

/// Parses `bytes` (named `source`, whose extension selects the format) and scales it to metres.
pub(crate) fn load_mesh(source: &str, bytes: &[u8], scale: f64) -> Result<Mesh, MeshProblem> {
    if bytes.is_empty() {
        return Err(MeshProblem::Empty);
    }
    let lower = source.to_ascii_lowercase();
    let (raw_vertices, triangles) = if lower.ends_with(".stl") {
        read_stl(bytes)?
    } else if lower.ends_with(".obj") {
        read_obj(bytes)?
    } else {
        return Err(MeshProblem::UnknownFormat);
    };
    let vertices: Vec<Point3<f64>> = raw_vertices.iter().map(|p| Point3::from(p.coords * scale)).collect();
    check_solid(&vertices, &triangles)?;
    Ok(Mesh { source: source.to_string(), vertices, triangles })
}

type RawMesh = (Vec<Point3<f64>>, Vec<[u32; 3]>);

fn read_stl(bytes: &[u8]) -> Result<RawMesh, MeshProblem> {
    let mesh = stl_io::read_stl(&mut Cursor::new(bytes)).map_err(|e| MeshProblem::Unreadable(e.to_string()))?;
    let vertices =
        mesh.vertices.iter().map(|v| Point3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))).collect();
    let mut triangles = Vec::with_capacity(mesh.faces.len());
    for face in &mesh.faces {
        let [a, b, c] = face.vertices;
        let index = |i: usize| u32::try_from(i).map_err(|_| MeshProblem::Unreadable("too many vertices".into()));
        triangles.push([index(a)?, index(b)?, index(c)?]);
    }
    Ok((vertices, triangles))
}

fn read_obj(bytes: &[u8]) -> Result<RawMesh, MeshProblem> {
    let options = tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
    let (models, _materials) =
        tobj::load_obj_buf(&mut Cursor::new(bytes), &options, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| MeshProblem::Unreadable(e.to_string()))?;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for model in &models {
        let base = u32::try_from(vertices.len()).map_err(|_| MeshProblem::Unreadable("too many vertices".into()))?;
        let positions = &model.mesh.positions;
        vertices
            .extend(positions.chunks_exact(3).map(|p| Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))));
        let count = u32::try_from(positions.len() / 3).unwrap_or(u32::MAX);
        for t in model.mesh.indices.chunks_exact(3) {
            if t.iter().any(|&i| i >= count) {
                return Err(MeshProblem::Unreadable("a face names a vertex that does not exist".into()));
            }
            triangles.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    Ok((vertices, triangles))
}

/// A solid: at least a tetrahedron, no degenerate triangle, and every edge (after merging coincident vertices)
/// shared by exactly two triangles.
fn check_solid(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> Result<(), MeshProblem> {
    if triangles.len() < 4 {
        return Err(MeshProblem::TooFewTriangles(triangles.len()));
    }
    // Coincident vertices are one vertex: STL repeats them per face, OBJ files often split them by normal.
    let mut canonical: HashMap<[u64; 3], u32> = HashMap::new();
    let mut merged = Vec::with_capacity(vertices.len());
    for p in vertices {
        let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let next = u32::try_from(canonical.len()).unwrap_or(u32::MAX);
        merged.push(*canonical.entry(key).or_insert(next));
    }
    let extent = bounding_diagonal(vertices);
    let min_area = (extent * extent * 1e-12).max(f64::MIN_POSITIVE);
    let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
    for (i, t) in triangles.iter().enumerate() {
        let [a, b, c] = t.map(|k| merged.get(k as usize).copied());
        let (Some(a), Some(b), Some(c)) = (a, b, c) else {
            return Err(MeshProblem::Degenerate { triangle: i });
        };
        let (pa, pb, pc) = (vertices[t[0] as usize], vertices[t[1] as usize], vertices[t[2] as usize]);
        let area = (pb - pa).cross(&(pc - pa)).norm() * 0.5;
        if a == b || b == c || a == c || area <= min_area {
            return Err(MeshProblem::Degenerate { triangle: i });
        }
        for (u, v) in [(a, b), (b, c), (c, a)] {
            *edges.entry((u.min(v), u.max(v))).or_insert(0) += 1;
        }
    }
    let open = edges.values().filter(|&&n| n != 2).count();
    if open > 0 {
        return Err(MeshProblem::Unclosed { edges: open });
    }
    Ok(())
}

fn bounding_diagonal(vertices: &[Point3<f64>]) -> f64 {
    let mut min = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut max = Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in vertices {
        min = min.inf(p);
        max = max.sup(p);
    }
    if vertices.is_empty() { 0.0 } else { (max - min).norm() }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TETRAHEDRON: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n";

    #[test]
    fn a_closed_obj_tetrahedron_loads_scaled() {
        let mesh = load_mesh("t.obj", TETRAHEDRON.as_bytes(), 0.001).unwrap();
        assert_eq!(mesh.triangles.len(), 4);
        let max_x = mesh.vertices.iter().map(|v| v.x).fold(f64::MIN, f64::max);
        assert!((max_x - 0.001).abs() < 1e-12, "{max_x}");
    }

    #[test]
    fn an_open_mesh_is_rejected() {
        let open = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 5 5 5\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 5\n";
        assert!(matches!(load_mesh("t.obj", open.as_bytes(), 1.0), Err(MeshProblem::Unclosed { .. })));
    }

    #[test]
    fn a_degenerate_triangle_is_rejected() {
        let flat = "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 4 3\n";
        assert_eq!(load_mesh("t.obj", flat.as_bytes(), 1.0).err(), Some(MeshProblem::Degenerate { triangle: 0 }));
    }

    #[test]
    fn an_empty_file_and_an_unknown_format_are_rejected() {
        assert_eq!(load_mesh("t.stl", b"", 1.0).err(), Some(MeshProblem::Empty));
        assert_eq!(load_mesh("t.ply", b"ply", 1.0).err(), Some(MeshProblem::UnknownFormat));
    }
}
