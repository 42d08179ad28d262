//! Triangle meshes for the MJCF import's mass properties: STL files (binary and ASCII) and
//! the volume, centre of mass and inertia MuJoCo's compiler gives a mesh geom.
//!
//! MuJoCo (`mjCMesh::Process`, read in MuJoCo's source to learn the rules; no code taken)
//! measures a mesh from its faces after the asset's `refpos`, `refquat` and `scale`: the
//! area-weighted centroid of the faces is the apex of one pyramid per face, whose signed
//! volumes give the volume and centre of mass, and the inertia follows from the faces'
//! second moments about that centre. The asset's `inertia` attribute picks the variant:
//! - `legacy` (MuJoCo 4.0.1's default, checked with MuJoCo itself: tools/fixtures/
//!   mesh_inertia.py): each pyramid's volume taken as positive, which overcounts a non-convex
//!   mesh;
//! - `exact`: signed volumes, exact for a closed, outward-oriented mesh;
//! - `shell`: the mass on the surface, by area;
//! - `convex`: the convex hull of the vertices, measured exactly ([`Mesh::convex_hull`]).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// How a mesh's mass is spread (MuJoCo's `<mesh inertia>`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshInertia {
    Legacy,
    Exact,
    Shell,
    Convex,
}

impl MeshInertia {
    /// The attribute's value as MJCF spells it.
    pub fn parse(s: &str) -> Option<MeshInertia> {
        Some(match s {
            "legacy" => MeshInertia::Legacy,
            "exact" => MeshInertia::Exact,
            "shell" => MeshInertia::Shell,
            "convex" => MeshInertia::Convex,
            _ => return None,
        })
    }
}

/// A triangle mesh: vertices [m] and faces (three vertex indices, counter-clockwise seen from
/// outside).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<Vector3<f64>>,
    pub faces: Vec<[usize; 3]>,
}

/// A mesh's mass properties per unit density: `measure` is its volume [m^3] (for `Shell`, its
/// area [m^2]), `com` its centre of mass and `inertia` the inertia tensor about the centre of
/// mass per unit density, both in the mesh's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshProperties {
    pub measure: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

/// Below this a face, an area or a volume counts as none (MuJoCo's mjMINVAL).
const MIN_VALUE: f64 = 1e-15;

/// Reads an STL file: binary (80-byte header, a count, 50 bytes a triangle) or ASCII (`solid`
/// ... `facet` ... `vertex x y z` ...). Each triangle gets its own three vertices (nothing
/// below needs them shared).
pub fn read_stl(bytes: &[u8]) -> Result<Mesh, String> {
    let binary_size = |n: usize| 84 + 50 * n;
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if bytes.len() == binary_size(n) {
            return read_binary(bytes, n);
        }
    }
    match std::str::from_utf8(bytes) {
        Ok(text) if text.trim_start().starts_with("solid") => read_ascii(text),
        _ => Err(format!(
            "not an STL file: {} bytes is neither a binary STL (84 + 50 per triangle, as its \
             count says) nor ASCII text starting with `solid`",
            bytes.len()
        )),
    }
}

fn read_binary(bytes: &[u8], n: usize) -> Result<Mesh, String> {
    let mut mesh = Mesh {
        vertices: Vec::with_capacity(3 * n),
        faces: Vec::with_capacity(n),
    };
    let f32_at = |at: usize| {
        f64::from(f32::from_le_bytes([
            bytes[at],
            bytes[at + 1],
            bytes[at + 2],
            bytes[at + 3],
        ]))
    };
    for t in 0..n {
        // Skip the normal (12 bytes): MuJoCo orients faces by their vertex order too.
        let at = 84 + 50 * t + 12;
        for v in 0..3 {
            let p = at + 12 * v;
            let x = Vector3::new(f32_at(p), f32_at(p + 4), f32_at(p + 8));
            if !x.iter().all(|c| c.is_finite()) {
                return Err(format!("triangle {t} has a vertex that is not finite"));
            }
            mesh.vertices.push(x);
        }
        mesh.faces.push([3 * t, 3 * t + 1, 3 * t + 2]);
    }
    Ok(mesh)
}

fn read_ascii(text: &str) -> Result<Mesh, String> {
    let mut mesh = Mesh::default();
    let mut pending: Vec<Vector3<f64>> = Vec::with_capacity(3);
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("vertex") => {
                let v: Vec<f64> = words
                    .map(|w| w.parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| format!("line {}: a vertex needs three numbers", i + 1))?;
                if v.len() != 3 || !v.iter().all(|c| c.is_finite()) {
                    return Err(format!(
                        "line {}: a vertex needs three finite numbers",
                        i + 1
                    ));
                }
                pending.push(Vector3::new(v[0], v[1], v[2]));
            }
            Some("endloop") => {
                if pending.len() != 3 {
                    return Err(format!(
                        "line {}: a facet has {} vertices; STL facets have three",
                        i + 1,
                        pending.len()
                    ));
                }
                let base = mesh.vertices.len();
                mesh.vertices.append(&mut pending);
                mesh.faces.push([base, base + 1, base + 2]);
            }
            _ => {}
        }
    }
    if mesh.faces.is_empty() {
        return Err("the ASCII STL file has no facets".into());
    }
    Ok(mesh)
}

impl Mesh {
    /// MuJoCo's transformations of an asset's vertices, in its order: `refpos` subtracted,
    /// the inverse of `refquat` applied, then `scale` per axis.
    pub fn transform(
        &mut self,
        refpos: Vector3<f64>,
        refquat: UnitQuaternion<f64>,
        scale: Vector3<f64>,
    ) {
        let inverse = refquat.inverse();
        for v in &mut self.vertices {
            *v = (inverse * (*v - refpos)).component_mul(&scale);
        }
    }

    /// The mass properties MuJoCo's compiler gives this mesh with `mode` (module docs), or why
    /// it cannot.
    pub fn properties(&self, mode: MeshInertia) -> Result<MeshProperties, String> {
        if mode == MeshInertia::Convex {
            // The hull is closed and convex: its signed pyramids are exact.
            return self.convex_hull()?.properties(MeshInertia::Exact);
        }
        let face = |f: &[usize; 3]| {
            let [a, b, c] = f.map(|i| self.vertices[i]);
            let cross = (b - a).cross(&(c - a));
            let len = cross.norm();
            let centre = (a + b + c) / 3.0;
            // A face too small to have a normal counts for nothing (as in MuJoCo).
            if len < MIN_VALUE {
                (0.0, Vector3::zeros(), centre)
            } else {
                (0.5 * len, cross / len, centre)
            }
        };
        if let Some(f) = self
            .faces
            .iter()
            .flatten()
            .find(|&&i| i >= self.vertices.len())
        {
            return Err(format!(
                "a face names vertex {f}, which the mesh does not have"
            ));
        }
        // The faces' area-weighted centroid.
        let (mut area, mut centroid) = (0.0, Vector3::zeros());
        for f in &self.faces {
            let (a, _, c) = face(f);
            area += a;
            centroid += a * c;
        }
        if area < MIN_VALUE {
            return Err("its surface area is too small (is it empty?)".into());
        }
        centroid /= area;
        // Each face's share of the measure: a pyramid from the centroid (volume), or its area.
        let share = |f: &[usize; 3], apex: &Vector3<f64>| {
            let (a, n, c) = face(f);
            match mode {
                MeshInertia::Shell => a,
                MeshInertia::Legacy => ((c - apex).dot(&n) * a / 3.0).abs(),
                _ => (c - apex).dot(&n) * a / 3.0,
            }
        };
        // Centre of mass: the pyramids' (three quarters of the way from the apex to the face
        // centre), or the faces' centres for a shell.
        let (mut measure, mut com) = (0.0, Vector3::zeros());
        for f in &self.faces {
            let s = share(f, &centroid);
            let c = face(f).2;
            measure += s;
            com += s * (0.75 * c + 0.25 * centroid);
        }
        if mode == MeshInertia::Shell {
            // MuJoCo weighs a shell's faces the same way (its centre of mass formula is the
            // solid one with the areas for volumes).
        } else if measure < MIN_VALUE {
            return Err(if measure < 0.0 {
                "its volume is negative (faces oriented inwards)".into()
            } else {
                "its volume is too small (try inertia=\"shell\")".into()
            });
        }
        com /= measure;
        // Second moments about the centre of mass: each face's pyramid (apex at the centre of
        // mass) or the face itself (shell).
        let mut p = Matrix3::<f64>::zeros();
        let mut total = 0.0;
        for f in &self.faces {
            let [d, e, g] = f.map(|i| self.vertices[i] - com);
            let (a, n, _) = face(f);
            let centre = (d + e + g) / 3.0;
            let volume = match mode {
                MeshInertia::Shell => a,
                MeshInertia::Legacy => (centre.dot(&n) * a / 3.0).abs(),
                _ => centre.dot(&n) * a / 3.0,
            };
            total += volume;
            let c = if mode == MeshInertia::Shell {
                12.0
            } else {
                20.0
            };
            for r in 0..3 {
                for s in r..3 {
                    let v = volume / c
                        * (2.0 * (d[r] * d[s] + e[r] * e[s] + g[r] * g[s])
                            + d[r] * e[s]
                            + d[s] * e[r]
                            + d[r] * g[s]
                            + d[s] * g[r]
                            + e[r] * g[s]
                            + e[s] * g[r]);
                    p[(r, s)] += v;
                    if r != s {
                        p[(s, r)] += v;
                    }
                }
            }
        }
        // Products of inertia to the inertia tensor.
        let trace = p.trace();
        let inertia = Matrix3::identity() * trace - p;
        Ok(MeshProperties {
            // MuJoCo keeps the measure of the second pass (the same faces about the centre of
            // mass; equal to the first for exact and shell, not for legacy).
            measure: total,
            com,
            inertia,
        })
    }
}

impl Mesh {
    /// The convex hull of the vertices, as a closed mesh with outward faces (what MuJoCo's
    /// `inertia="convex"` measures; MuJoCo builds it with qhull). Incremental: a first
    /// tetrahedron, then each point outside the hull so far replaces the faces it sees by a fan
    /// from their horizon. Points within 1e-12 of the mesh's size of a face count as on it.
    pub fn convex_hull(&self) -> Result<Mesh, String> {
        let p = &self.vertices;
        if p.len() < 4 {
            return Err("a convex hull needs at least four vertices".into());
        }
        let (lo, hi) = p.iter().fold(
            (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            ),
            |(lo, hi), v| (lo.inf(v), hi.sup(v)),
        );
        let eps = 1e-12 * (hi - lo).norm().max(f64::MIN_POSITIVE);
        let flat = || Err("its vertices are flat (a hull with no volume)".to_string());
        // The first tetrahedron: far apart points, so that it is well shaped.
        let a = (0..p.len())
            .min_by(|&i, &j| p[i].x.total_cmp(&p[j].x))
            .unwrap_or(0);
        let farthest = |score: &dyn Fn(&Vector3<f64>) -> f64| {
            (0..p.len())
                .map(|i| (i, score(&p[i])))
                .max_by(|x, y| x.1.total_cmp(&y.1))
                .unwrap_or((0, 0.0))
        };
        let (b, d) = farthest(&|v| (v - p[a]).norm());
        if d <= eps {
            return flat();
        }
        let line = (p[b] - p[a]) / d;
        let (c, d) = farthest(&|v| (v - p[a]).cross(&line).norm());
        if d <= eps {
            return flat();
        }
        let normal = (p[b] - p[a]).cross(&(p[c] - p[a])).normalize();
        let (e, d) = farthest(&|v| (v - p[a]).dot(&normal).abs());
        if d <= eps {
            return flat();
        }
        let mut faces: Vec<[usize; 3]> = if (p[e] - p[a]).dot(&normal) > 0.0 {
            vec![[a, c, b], [a, b, e], [b, c, e], [c, a, e]]
        } else {
            vec![[a, b, c], [a, e, b], [b, e, c], [c, e, a]]
        };
        let plane = |f: &[usize; 3]| {
            let n = (p[f[1]] - p[f[0]]).cross(&(p[f[2]] - p[f[0]]));
            let len = n.norm();
            (if len > 0.0 { n / len } else { n }, p[f[0]])
        };
        let mut planes: Vec<(Vector3<f64>, Vector3<f64>)> = faces.iter().map(plane).collect();
        let mut visible: Vec<bool> = Vec::new();
        let mut edges: Vec<(usize, usize)> = Vec::new();
        for (i, x) in p.iter().enumerate() {
            if [a, b, c, e].contains(&i) {
                continue;
            }
            visible.clear();
            visible.extend(planes.iter().map(|(n, o)| n.dot(&(x - o)) > eps));
            if !visible.iter().any(|&v| v) {
                continue;
            }
            // The horizon: the seen faces' edges whose twin belongs to a face not seen.
            edges.clear();
            for (f, _) in faces.iter().zip(&visible).filter(|(_, &v)| v) {
                edges.extend([(f[0], f[1]), (f[1], f[2]), (f[2], f[0])]);
            }
            let horizon: Vec<(usize, usize)> = edges
                .iter()
                .copied()
                .filter(|&(u, v)| !edges.contains(&(v, u)))
                .collect();
            let mut k = 0;
            faces.retain(|_| {
                k += 1;
                !visible[k - 1]
            });
            let mut k = 0;
            planes.retain(|_| {
                k += 1;
                !visible[k - 1]
            });
            for (u, v) in horizon {
                let f = [u, v, i];
                planes.push(plane(&f));
                faces.push(f);
            }
        }
        Ok(Mesh {
            vertices: self.vertices.clone(),
            faces,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed box [0, a] x [0, b] x [0, c], faces outward.
    fn cuboid(a: f64, b: f64, c: f64) -> Mesh {
        let v = |x: f64, y: f64, z: f64| Vector3::new(x * a, y * b, z * c);
        let vertices = vec![
            v(0., 0., 0.),
            v(1., 0., 0.),
            v(1., 1., 0.),
            v(0., 1., 0.),
            v(0., 0., 1.),
            v(1., 0., 1.),
            v(1., 1., 1.),
            v(0., 1., 1.),
        ];
        let faces = vec![
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [2, 3, 7],
            [2, 7, 6],
            [1, 2, 6],
            [1, 6, 5],
            [0, 4, 7],
            [0, 7, 3],
        ];
        Mesh { vertices, faces }
    }

    #[test]
    fn a_box_has_the_closed_form_volume_centre_and_inertia_in_every_solid_mode() {
        let (a, b, c) = (0.03, 0.02, 0.05);
        for mode in [MeshInertia::Legacy, MeshInertia::Exact] {
            let p = cuboid(a, b, c).properties(mode).unwrap();
            assert!((p.measure - a * b * c).abs() < 1e-18, "{mode:?}");
            assert!((p.com - Vector3::new(a, b, c) / 2.0).norm() < 1e-15);
            let v = a * b * c;
            let expected = Matrix3::from_diagonal(&Vector3::new(
                v * (b * b + c * c) / 12.0,
                v * (a * a + c * c) / 12.0,
                v * (a * a + b * b) / 12.0,
            ));
            assert!(
                (p.inertia - expected).norm() < 1e-20,
                "{mode:?}: {}",
                p.inertia
            );
        }
        // A shell box: the mass on its six faces, by area.
        let p = cuboid(a, b, c).properties(MeshInertia::Shell).unwrap();
        assert!((p.measure - 2.0 * (a * b + b * c + a * c)).abs() < 1e-16);
        assert!((p.com - Vector3::new(a, b, c) / 2.0).norm() < 1e-15);
        // I_xx of a shell box: the two x faces (b c each, plates about their own centre, at
        // no offset along the axes that count), the y faces (a c, at +-b/2) and z faces.
        let ixx = 2.0 * (b * c) * (b * b + c * c) / 12.0
            + 2.0 * (a * c) * (c * c / 12.0 + b * b / 4.0)
            + 2.0 * (a * b) * (b * b / 12.0 + c * c / 4.0);
        assert!(
            (p.inertia[(0, 0)] - ixx).abs() < 1e-20,
            "{} vs {ixx}",
            p.inertia[(0, 0)]
        );
    }

    #[test]
    fn inward_faces_empty_meshes_and_flat_hulls_are_errors() {
        let mut m = cuboid(0.01, 0.01, 0.01);
        for f in &mut m.faces {
            f.swap(1, 2);
        }
        assert!(m
            .properties(MeshInertia::Exact)
            .unwrap_err()
            .contains("negative"));
        // Legacy takes every pyramid as positive: the same box.
        assert!((m.properties(MeshInertia::Legacy).unwrap().measure - 1e-6).abs() < 1e-18);
        assert!(Mesh::default().properties(MeshInertia::Exact).is_err());
        // A flat mesh has no hull.
        let mut flat = cuboid(1.0, 1.0, 1.0);
        for v in &mut flat.vertices {
            v.z = 0.0;
        }
        assert!(flat.convex_hull().unwrap_err().contains("flat"));
    }

    /// The hull of a box's corners with points inside and on its faces, in a seeded order, is
    /// the box: its exact properties are the box's.
    #[test]
    fn the_convex_hull_of_a_box_and_points_inside_it_is_the_box() {
        let (a, b, c) = (0.03, 0.02, 0.05);
        let mut m = cuboid(a, b, c);
        let mut seed = 3u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200 {
            let x = Vector3::new(a * next(), b * next(), c * next());
            // Some on a face, exactly.
            let x = if next() < 0.2 {
                Vector3::new(x.x, x.y, c)
            } else {
                x
            };
            m.vertices.insert(0, x);
            for f in &mut m.faces {
                *f = f.map(|i| i + 1);
            }
        }
        let hull = m.convex_hull().unwrap();
        let p = hull.properties(MeshInertia::Exact).unwrap();
        let q = cuboid(a, b, c).properties(MeshInertia::Exact).unwrap();
        assert!(
            (p.measure - q.measure).abs() < 1e-18,
            "{} vs {}",
            p.measure,
            q.measure
        );
        assert!((p.com - q.com).norm() < 1e-15);
        assert!((p.inertia - q.inertia).norm() < 1e-20);
        // Closed: every edge once each way.
        let mut edges: Vec<(usize, usize)> = hull
            .faces
            .iter()
            .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
            .collect();
        edges.sort_unstable();
        for &(u, v) in &edges {
            assert!(edges.binary_search(&(v, u)).is_ok());
        }
        assert_eq!(m.properties(MeshInertia::Convex).unwrap(), p);
    }

    #[test]
    fn binary_and_ascii_stl_read_the_same_triangles() {
        let m = cuboid(0.5, 0.25, 2.0);
        let mut bin = vec![0u8; 80];
        bin.extend((m.faces.len() as u32).to_le_bytes());
        let mut ascii = String::from("solid box\n");
        for f in &m.faces {
            bin.extend([0u8; 12]);
            ascii.push_str(" facet normal 0 0 0\n  outer loop\n");
            for &i in f {
                for c in m.vertices[i].iter() {
                    bin.extend((*c as f32).to_le_bytes());
                }
                let v = m.vertices[i];
                ascii.push_str(&format!("   vertex {} {} {}\n", v.x, v.y, v.z));
            }
            bin.extend([0u8; 2]);
            ascii.push_str("  endloop\n endfacet\n");
        }
        ascii.push_str("endsolid box\n");
        let (a, b) = (read_stl(&bin).unwrap(), read_stl(ascii.as_bytes()).unwrap());
        assert_eq!(a, b);
        assert_eq!(a.faces.len(), 12);
        let p = a.properties(MeshInertia::Exact).unwrap();
        assert!((p.measure - 0.25).abs() < 1e-15);
        // Truncated binary and text that is no STL are errors.
        assert!(read_stl(&bin[..bin.len() - 1]).is_err());
        assert!(read_stl(b"hello").is_err());
        assert!(read_stl(b"solid x\n facet\n outer loop\n vertex 1 2\n").is_err());
    }
}
