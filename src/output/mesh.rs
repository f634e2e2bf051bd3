//! Closed triangle meshes for `export --format stl|obj`: the workspace's boundary surface
//! extracted from the voxel field, and the usable cylinder and box, with their binary STL and
//! Wavefront OBJ encodings.
//!
//! The surface is marching tetrahedra (each cube of the lattice of voxel centres cut into the
//! six Kuhn tetrahedra along its main diagonal) on the feasible voxels: every feasible centre
//! lies inside it and every other centre outside, so that no voxel is lost, however thin the
//! part it belongs to. Where the surface crosses an edge between a centre inside and one outside
//! is read from the occupancy smoothed by [1, 2, 1] / 4 along each axis, cut at one half (so
//! that a slanted wall comes out flat rather than as steps), kept 1/8 of the edge from either
//! end ([`T_EDGE`]: a voxel thinner than the smoothing is a small bump, not lost). Unlike marching
//! cubes' classic table (holes at ambiguous faces) or naive surface nets (an edge shared by four
//! faces where a face of the lattice has feasible voxels on one diagonal only), the level set of
//! a field on a simplicial complex is a closed 2-manifold: each edge of the mesh lies in one face
//! of the complex (or inside one tetrahedron) and is shared by exactly the two triangles on its
//! sides. The field is padded by one empty layer, so the surface closes at the grid's faces too.

use std::collections::HashMap;
use std::fmt::Write as _;

/// A triangle mesh: vertices (in the design's length unit) and triangles as vertex indices,
/// each wound counter-clockwise seen from outside (the right-hand normal points out).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    pub vertices: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// The enclosed volume by the divergence theorem: Σ p₀ · (p₁ × p₂) / 6 over the triangles
    /// (positive for outward winding).
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                dot(a, cross(b, c)) / 6.0
            })
            .sum()
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The sum of the [1, 2, 1] weights along three axes: the smoothed occupancy runs 0..=64.
const FULL: u8 = 64;

/// The level of the smoothed occupancy the crossings are read at, in 64ths: between two
/// integers, so that no sample lies on it and no triangle degenerates to a point (every
/// crossing lies at least 1/128 of an edge from its ends).
const ISO: f64 = 31.5;

/// The nearest a crossing comes to either end of its edge, as a share of the edge. Where the
/// smoothed field does not cross between a centre inside and one outside (a feasible voxel
/// standing out of the smoothed surface, or an infeasible one sunk into it) the crossing sits
/// this close to the smoothed surface's side, a small bump or dent rather than a spike, and no
/// triangle is a sliver.
const T_EDGE: f64 = 0.125;

/// The even permutations of (0, 1, 2, 3): a positively oriented tetrahedron stays positive when
/// its vertices are taken in any of these orders.
const EVEN: [[usize; 4]; 12] = [
    [0, 1, 2, 3],
    [0, 2, 3, 1],
    [0, 3, 1, 2],
    [1, 0, 3, 2],
    [1, 2, 0, 3],
    [1, 3, 2, 0],
    [2, 0, 1, 3],
    [2, 1, 3, 0],
    [2, 3, 0, 1],
    [3, 0, 2, 1],
    [3, 1, 0, 2],
    [3, 2, 1, 0],
];

/// The closed surface of the `inside` voxels of a grid of `dims` voxels (x fastest, then y,
/// then z), the voxel (i, j, k) centred at `origin + (i + ½, j + ½, k + ½) · h`. Empty when no
/// voxel is inside.
pub fn isosurface(dims: [u32; 3], inside: &[bool], origin: [f64; 3], h: f64) -> TriMesh {
    let [nx, ny, nz] = dims.map(|d| d as usize);
    assert_eq!(inside.len(), nx * ny * nz, "one flag a voxel");
    // The padded lattice: one empty layer on every side.
    let p = [nx + 2, ny + 2, nz + 2];
    let at = |i: usize, j: usize, k: usize| (k * p[1] + j) * p[0] + i;
    let mut occupied = vec![false; p[0] * p[1] * p[2]];
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                occupied[at(i + 1, j + 1, k + 1)] = inside[(k * ny + j) * nx + i];
            }
        }
    }
    // [1, 2, 1] along each axis, outside the lattice taken as empty: 0..=64.
    let mut field: Vec<u8> = occupied.iter().map(|&o| u8::from(o)).collect();
    for axis in 0..3 {
        let stride = [1, p[0], p[0] * p[1]][axis];
        let len = p[axis];
        let before = field.clone();
        for (s, out) in field.iter_mut().enumerate() {
            let c = (s / stride) % len;
            let lo = if c > 0 { before[s - stride] } else { 0 };
            let hi = if c + 1 < len { before[s + stride] } else { 0 };
            *out = lo + 2 * before[s] + hi;
        }
    }
    debug_assert!(field.iter().all(|&v| v <= FULL));
    let position = |s: usize| {
        let (i, j, k) = (s % p[0], (s / p[0]) % p[1], s / (p[0] * p[1]));
        // Lattice point (i, j, k) is the centre of voxel (i - 1, j - 1, k - 1).
        [
            origin[0] + (i as f64 - 0.5) * h,
            origin[1] + (j as f64 - 0.5) * h,
            origin[2] + (k as f64 - 0.5) * h,
        ]
    };
    let corner = |c: usize| [c & 1, (c >> 1) & 1, c >> 2];
    let offset = |c: usize| {
        let [dx, dy, dz] = corner(c);
        dx + dy * p[0] + dz * p[0] * p[1]
    };
    // The six Kuhn tetrahedra of a cube as corner numbers (bit 0 x, bit 1 y, bit 2 z): the
    // paths 0 → e_a → e_a + e_b → 7, each ordered to a positive volume.
    let tets: Vec<[usize; 4]> = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ]
    .iter()
    .map(|&[a, b, _]| {
        let (ea, eb) = (1 << a, 1 << b);
        let mut t = [0, ea, ea | eb, 7];
        let v = t.map(|c| corner(c).map(|x| x as f64));
        if dot(sub(v[1], v[0]), cross(sub(v[2], v[0]), sub(v[3], v[0]))) < 0.0 {
            t.swap(2, 3);
        }
        t
    })
    .collect();
    let mut mesh = TriMesh::default();
    // A crossing vertex per lattice edge: the key is its lower end's index times 8 plus its
    // direction (the corner number of the upper end less the lower: every Kuhn edge rises).
    let mut on_edge: HashMap<u64, u32> = HashMap::new();
    // A crossing vertex per lattice edge of a cube at `base` between its corners `ca`, `cb`:
    // along a Kuhn path each corner's bits hold the one before's, so the lower end is the
    // smaller number, and the edge's key is that end's index times 8 plus the bits it adds.
    let mut vertex = |base: usize, ca: usize, cb: usize, mesh: &mut TriMesh| -> u32 {
        let (lo, hi) = (base + offset(ca.min(cb)), base + offset(ca.max(cb)));
        *on_edge
            .entry(lo as u64 * 8 + (ca ^ cb) as u64)
            .or_insert_with(|| {
                let (a, b) = if occupied[lo] { (lo, hi) } else { (hi, lo) };
                let (va, vb) = (f64::from(field[a]), f64::from(field[b]));
                // From the inside end a towards b.
                let t = if va > vb {
                    ((va - ISO) / (va - vb)).clamp(T_EDGE, 1.0 - T_EDGE)
                } else {
                    0.5
                };
                let (pa, pb) = (position(a), position(b));
                mesh.vertices
                    .push([0, 1, 2].map(|x| pa[x] + t * (pb[x] - pa[x])));
                (mesh.vertices.len() - 1) as u32
            })
    };
    for k in 0..p[2] - 1 {
        for j in 0..p[1] - 1 {
            for i in 0..p[0] - 1 {
                let base = at(i, j, k);
                let cube: [usize; 8] = std::array::from_fn(|c| base + offset(c));
                let inside: [bool; 8] = cube.map(|s| occupied[s]);
                if inside.iter().all(|&x| x) || inside.iter().all(|&x| !x) {
                    continue;
                }
                for t in &tets {
                    let ins = t.map(|c| inside[c]);
                    let count = ins.iter().filter(|&&x| x).count();
                    match count {
                        1 | 3 => {
                            // The lone vertex (inside alone, or outside alone) first, in an
                            // even order: the triangle on its three edges faces away from it.
                            let lone = (0..4).find(|&v| ins[v] == (count == 1)).unwrap();
                            let q = EVEN.iter().find(|q| q[0] == lone).unwrap();
                            let e = [1, 2, 3].map(|n| vertex(base, t[q[0]], t[q[n]], &mut mesh));
                            mesh.triangles
                                .push(if count == 1 { e } else { [e[0], e[2], e[1]] });
                        }
                        2 => {
                            // Inside (a, b), outside (c, d), in an even order: the quad ac, ad,
                            // bd, bc faces from a, b towards c, d.
                            let q = EVEN.iter().find(|q| ins[q[0]] && ins[q[1]]).unwrap();
                            let [a, b, c, d] = q.map(|v| t[v]);
                            let ac = vertex(base, a, c, &mut mesh);
                            let ad = vertex(base, a, d, &mut mesh);
                            let bd = vertex(base, b, d, &mut mesh);
                            let bc = vertex(base, b, c, &mut mesh);
                            mesh.triangles.push([ac, ad, bd]);
                            mesh.triangles.push([ac, bd, bc]);
                        }
                        _ => {}
                    }
                }
            }
        }
    }
    mesh
}

/// A closed prism about the z axis from `z_lo` to `z_hi`: a regular polygon of `sides`
/// vertices on the circle of `radius` (inscribed: it lies within the cylinder), capped by fans
/// from the axis.
pub fn cylinder(radius: f64, z_lo: f64, z_hi: f64, sides: u32) -> TriMesh {
    let n = sides.max(3);
    let mut m = TriMesh::default();
    for z in [z_lo, z_hi] {
        for s in 0..n {
            let a = std::f64::consts::TAU * f64::from(s) / f64::from(n);
            m.vertices.push([radius * a.cos(), radius * a.sin(), z]);
        }
    }
    let (bottom, top) = (2 * n, 2 * n + 1);
    m.vertices.push([0.0, 0.0, z_lo]);
    m.vertices.push([0.0, 0.0, z_hi]);
    for s in 0..n {
        let t = (s + 1) % n;
        // Side quad (counter-clockwise seen from outside), the bottom cap seen from below, the
        // top from above.
        m.triangles.push([s, t, n + t]);
        m.triangles.push([s, n + t, n + s]);
        m.triangles.push([bottom, t, s]);
        m.triangles.push([top, n + s, n + t]);
    }
    m
}

/// The closed box |x|, |y| ≤ half, z_lo ≤ z ≤ z_hi.
pub fn cuboid(half: f64, z_lo: f64, z_hi: f64) -> TriMesh {
    let vertices = (0..8)
        .map(|c| {
            [
                if c & 1 == 0 { -half } else { half },
                if c & 2 == 0 { -half } else { half },
                if c & 4 == 0 { z_lo } else { z_hi },
            ]
        })
        .collect();
    // Each face as corners counter-clockwise seen from outside, split along one diagonal.
    let faces: [[u32; 4]; 6] = [
        [0, 2, 3, 1], // z = z_lo
        [4, 5, 7, 6], // z = z_hi
        [0, 1, 5, 4], // y = -half
        [2, 6, 7, 3], // y = +half
        [0, 4, 6, 2], // x = -half
        [1, 3, 7, 5], // x = +half
    ];
    let triangles = faces
        .iter()
        .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
        .collect();
    TriMesh {
        vertices,
        triangles,
    }
}

/// Binary STL: an 80-byte header (`header`, cut to 80 bytes, never starting with "solid", which
/// readers take for ASCII STL), the triangle count, then per triangle its unit normal, its three
/// corners (f32, little-endian) and a zero attribute.
pub fn stl(mesh: &TriMesh, header: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(84 + 50 * mesh.triangles.len());
    let mut head = [b' '; 80];
    let text = header.as_bytes();
    let n = text.len().min(80);
    head[..n].copy_from_slice(&text[..n]);
    if head.starts_with(b"solid") {
        head[0] = b'_';
    }
    out.extend_from_slice(&head);
    out.extend_from_slice(&(mesh.triangles.len() as u32).to_le_bytes());
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
        let n = cross(sub(b, a), sub(c, a));
        let len = dot(n, n).sqrt();
        let n = if len > 0.0 { n.map(|x| x / len) } else { n };
        for v in [n, a, b, c] {
            for x in v {
                out.extend_from_slice(&(x as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&0u16.to_le_bytes());
    }
    out
}

/// Wavefront OBJ: the `comments` (one `#` line each), then each mesh as a named object (`o`
/// and a `g` of the same name, for readers that split on either), its vertices (f32 precision,
/// as STL) and faces (1-based, counting from the file's first vertex).
pub fn obj(meshes: &[(&str, &TriMesh)], comments: &[String]) -> Vec<u8> {
    let mut s = String::new();
    for c in comments {
        let _ = writeln!(s, "# {c}");
    }
    let mut first = 1u64;
    for (name, m) in meshes {
        let _ = writeln!(s, "o {name}\ng {name}");
        for v in &m.vertices {
            let _ = writeln!(s, "v {} {} {}", v[0] as f32, v[1] as f32, v[2] as f32);
        }
        for t in &m.triangles {
            let [a, b, c] = t.map(|i| first + u64::from(i));
            let _ = writeln!(s, "f {a} {b} {c}");
        }
        first += m.vertices.len() as u64;
    }
    s.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every undirected edge in exactly two triangles, once each way (consistent winding).
    fn closed(m: &TriMesh) -> bool {
        let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &m.triangles {
            for e in 0..3 {
                *directed.entry((t[e], t[(e + 1) % 3])).or_default() += 1;
            }
        }
        directed
            .iter()
            .all(|(&(a, b), &n)| n == 1 && directed.get(&(b, a)) == Some(&1))
    }

    #[test]
    fn primitives_are_closed_with_their_volume() {
        let c = cylinder(2.0, -1.0, 3.0, 256);
        assert!(closed(&c));
        let exact = std::f64::consts::PI * 4.0 * 4.0;
        assert!((c.volume() - exact).abs() < 1e-3 * exact, "{}", c.volume());
        let b = cuboid(1.5, 0.5, 2.5);
        assert!(closed(&b));
        assert!((b.volume() - 9.0 * 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_checkerboard_is_still_edge_manifold() {
        // Diagonal neighbours only: naive surface nets shares an edge among four faces here.
        let dims = [4, 4, 4];
        let inside: Vec<bool> = (0..64)
            .map(|s| {
                let (i, j, k) = (s % 4, (s / 4) % 4, s / 16);
                (i + j + k) % 2 == 0 && (1..3).contains(&i) && (1..3).contains(&j)
            })
            .collect();
        let m = isosurface(dims, &inside, [0.0; 3], 1.0);
        assert!(!m.triangles.is_empty());
        assert!(closed(&m));
        assert!(m.volume() > 0.0);
    }

    /// A block of 8 × 6 × 4 voxels, then the same block in voxels half as large: the flat faces
    /// lie on the voxels' faces (about halfway between the centres in and out), only the edges and
    /// corners are rounded, by about a voxel, so the missing share halves with the voxel.
    #[test]
    fn a_block_encloses_its_voxels_less_the_rounded_edges() {
        let mut missing = Vec::new();
        for s in [1, 2] {
            let (h, n) = (1.0 / f64::from(s), [10 * s, 8 * s, 6 * s]);
            let inside: Vec<bool> = (0..n[0] * n[1] * n[2])
                .map(|v| {
                    let (i, j, k) = (v % n[0], (v / n[0]) % n[1], v / (n[0] * n[1]));
                    (s..9 * s).contains(&i) && (s..7 * s).contains(&j) && (s..5 * s).contains(&k)
                })
                .collect();
            let m = isosurface(n, &inside, [1.0, 2.0, 3.0], h);
            assert!(closed(&m));
            let voxels = 8.0 * 6.0 * 4.0;
            missing.push(1.0 - m.volume() / voxels);
            let xs: Vec<f64> = m.vertices.iter().map(|v| v[0]).collect();
            let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            // Within 1/64 of a voxel: the cut is at 31.5/64, not one half.
            assert!(
                (lo - 2.0).abs() <= h / 64.0 && (hi - 10.0).abs() <= h / 64.0,
                "{lo} {hi}"
            );
        }
        assert!(missing[0] > 0.0 && missing[0] < 0.2, "{missing:?}");
        assert!(
            missing[1] > 0.0 && missing[1] < 0.6 * missing[0],
            "{missing:?}"
        );
    }
}
