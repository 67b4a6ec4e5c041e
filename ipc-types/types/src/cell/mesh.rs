//! Loading STL and OBJ meshes named by a cell file, and rejecting the ones physics cannot use.
//!
//! The twin treats a mesh as a solid: a mesh with holes in its surface or with zero-area triangles gives contacts
//! that are wrong in ways that look like physics, so both are input errors here rather than surprises later. So
//! are a vertex that is not a finite number, and a surface that is not consistently wound with its normals
//! outwards (the twin builds the mesh as an oriented solid: a flipped triangle turns its inside out there).

use std::collections::HashMap;
use std::io::Cursor;

use nalgebra::Point3;

use super::model::Mesh;

/// Why a mesh cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum MeshProblem {
    Empty,
    UnknownFormat,
    Unreadable(String),
    TooFewTriangles(usize),
    Degenerate {
        triangle: usize,
    },
    Unclosed {
        edges: usize,
    },
    NonFinite {
        vertex: usize,
        triangle: Option<usize>,
    },
    /// Triangle `triangle` runs an edge the same way as its neighbour `neighbour`: one of the two is flipped.
    Flipped {
        triangle: usize,
        neighbour: usize,
    },
    /// Consistently wound, but with the normals inwards (a negative signed volume).
    Inward {
        volume: f64,
    },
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
            MeshProblem::NonFinite { vertex, triangle } => {
                write!(f, "vertex {vertex} (counting from 0 in the order triangles use them) is not a finite number")?;
                match triangle {
                    Some(t) => write!(f, "; triangle {t} uses it"),
                    None => Ok(()),
                }
            }
            MeshProblem::Flipped { triangle, neighbour } => write!(
                f,
                "triangle {triangle} is wound against its neighbour, triangle {neighbour} (they run their shared \
                 edge the same way): every triangle must be counter-clockwise seen from outside"
            ),
            MeshProblem::Inward { volume } => write!(
                f,
                "the triangles are wound with their normals inwards (signed volume {volume:.3e} m³ from triangle 0 \
                 on): reverse every triangle's winding, counter-clockwise seen from outside"
            ),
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
    if let Some(vertex) = vertices.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
        let used = u32::try_from(vertex).ok();
        let triangle = triangles.iter().position(|t| used.is_some_and(|v| t.contains(&v)));
        return Err(MeshProblem::NonFinite { vertex, triangle });
    }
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
        // By exact value: -0.0 and 0.0 are one coordinate (their bits differ).
        let bits = |c: f64| if c == 0.0 { 0u64 } else { c.to_bits() };
        let key = [bits(p.x), bits(p.y), bits(p.z)];
        let next = u32::try_from(canonical.len()).unwrap_or(u32::MAX);
        merged.push(*canonical.entry(key).or_insert(next));
    }
    let extent = bounding_diagonal(vertices);
    let min_area = (extent * extent * 1e-12).max(f64::MIN_POSITIVE);
    let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
    let mut corners: Vec<[u32; 3]> = Vec::with_capacity(triangles.len());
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
        corners.push([a, b, c]);
    }
    let open = edges.values().filter(|&&n| n != 2).count();
    if open > 0 {
        return Err(MeshProblem::Unclosed { edges: open });
    }
    check_winding(&corners)?;
    // Consistent: the sign of the enclosed volume says whether the normals point out.
    let volume: f64 = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|k| vertices[k as usize].coords);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum();
    if volume < 0.0 {
        return Err(MeshProblem::Inward { volume });
    }
    Ok(())
}

/// Every edge of a closed surface borders two triangles; consistently wound, they run it in opposite directions.
/// Orientations are propagated from triangle 0 over shared edges: the triangles that disagree with it are the
/// flipped ones when they are fewer (else the others are), and the first of them is named with its neighbour.
fn check_winding(corners: &[[u32; 3]]) -> Result<(), MeshProblem> {
    let directed = |t: &[u32; 3]| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])];
    let mut by_edge: HashMap<(u32, u32), Vec<(usize, bool)>> = HashMap::new();
    for (i, t) in corners.iter().enumerate() {
        for (u, v) in directed(t) {
            by_edge.entry((u.min(v), u.max(v))).or_default().push((i, u < v));
        }
    }
    // flip[i]: whether triangle i must be reversed to agree with triangle 0 (None: not reached yet).
    let mut flip: Vec<Option<bool>> = vec![None; corners.len()];
    let mut conflict: Option<(usize, usize)> = None;
    for start in 0..corners.len() {
        if flip[start].is_some() {
            continue;
        }
        flip[start] = Some(false);
        let mut stack = vec![start];
        while let Some(i) = stack.pop() {
            let mine = flip[i].unwrap_or(false);
            for (u, v) in directed(&corners[i]) {
                let forward = (u < v) != mine;
                for &(j, their_forward) in by_edge.get(&(u.min(v), u.max(v))).map_or(&[][..], Vec::as_slice) {
                    if j == i {
                        continue;
                    }
                    // Agreeing neighbours run the shared edge the other way.
                    let needed = their_forward == forward;
                    match flip[j] {
                        None => {
                            flip[j] = Some(needed);
                            stack.push(j);
                        }
                        Some(f) if f != needed => conflict = conflict.or(Some((j, i))),
                        Some(_) => {}
                    }
                }
            }
        }
    }
    let flipped: Vec<usize> = (0..corners.len()).filter(|&i| flip[i] == Some(true)).collect();
    let kept = corners.len() - flipped.len();
    let odd_one = if flipped.is_empty() {
        None
    } else if flipped.len() <= kept {
        flipped.first().copied()
    } else {
        (0..corners.len()).find(|i| flip[*i] == Some(false))
    };
    let neighbour_of = |t: usize| {
        directed(&corners[t]).iter().find_map(|(u, v)| {
            by_edge
                .get(&((*u).min(*v), (*u).max(*v)))?
                .iter()
                .find(|(j, forward)| *j != t && *forward == (u < v))
                .map(|(j, _)| *j)
        })
    };
    if let Some(t) = odd_one {
        return Err(MeshProblem::Flipped { triangle: t, neighbour: neighbour_of(t).unwrap_or(t) });
    }
    // A surface that cannot be wound consistently at all (one-sided).
    if let Some((t, neighbour)) = conflict {
        return Err(MeshProblem::Flipped { triangle: t, neighbour });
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
    fn a_non_finite_vertex_is_named() {
        let nan = "v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n";
        // The index is the loaded mesh's (an OBJ's vertices are numbered by first use); the triangle is the file's.
        let problem = load_mesh("t.obj", nan.as_bytes(), 1.0).err();
        assert!(matches!(problem, Some(MeshProblem::NonFinite { triangle: Some(0), .. })), "{problem:?}");
        // A binary STL carries any bits: one facet whose third corner's x is NaN.
        let mut stl = vec![0u8; 80];
        stl.extend(1u32.to_le_bytes());
        for v in [0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, f32::NAN, 0.0, 0.0] {
            stl.extend(v.to_le_bytes());
        }
        stl.extend([0, 0]);
        let problem = load_mesh("t.stl", &stl, 1.0).err();
        assert!(matches!(problem, Some(MeshProblem::NonFinite { triangle: Some(0), .. })), "{problem:?}");
    }

    #[test]
    fn minus_zero_is_zero_when_vertices_merge() {
        // The same tetrahedron, with one face naming the origin as -0: one vertex, a closed solid.
        let signed = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv -0 -0 0\nf 1 3 2\nf 5 2 4\nf 2 3 4\nf 1 4 3\n";
        assert!(load_mesh("t.obj", signed.as_bytes(), 1.0).is_ok());
    }

    #[test]
    fn a_flipped_triangle_and_an_inward_surface_are_rejected() {
        let one_flipped = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 4 3\nf 1 4 3\n";
        assert!(matches!(
            load_mesh("t.obj", one_flipped.as_bytes(), 1.0),
            Err(MeshProblem::Flipped { triangle: 2, .. })
        ));
        let first_flipped = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 4 3\n";
        assert!(matches!(
            load_mesh("t.obj", first_flipped.as_bytes(), 1.0),
            Err(MeshProblem::Flipped { triangle: 0, .. })
        ));
        let inward = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 4 2\nf 2 4 3\nf 1 3 4\n";
        assert!(matches!(load_mesh("t.obj", inward.as_bytes(), 1.0), Err(MeshProblem::Inward { .. })));
    }

    #[test]
    fn an_empty_file_and_an_unknown_format_are_rejected() {
        assert_eq!(load_mesh("t.stl", b"", 1.0).err(), Some(MeshProblem::Empty));
        assert_eq!(load_mesh("t.ply", b"ply", 1.0).err(), Some(MeshProblem::UnknownFormat));
    }
}
