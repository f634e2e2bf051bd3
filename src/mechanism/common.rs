//! Maths every mechanism shares: the forward kinematics of three spheres (both the 3-PUU's
//! limbs and the rotary delta's forearms meet at a point a fixed length from three centres).

use crate::geometry::Vec3;

/// The real solutions of the forward kinematics (docs/model.md §3).
#[derive(Debug, Clone, PartialEq)]
pub enum ForwardSolutions {
    /// No real solution: the three spheres do not meet.
    None,
    /// One or two solutions, sorted by increasing z; the first is the working one.
    Points(Vec<Vec3>),
    /// The sphere centres are collinear (or coincide): no isolated solutions.
    Degenerate,
}

impl ForwardSolutions {
    /// The working solution: the one with the smaller p_z.
    pub fn working(&self) -> Option<Vec3> {
        match self {
            ForwardSolutions::Points(v) => v.first().copied(),
            _ => None,
        }
    }
}

/// The points at distance `radius` from each of three centres (sorted by increasing z), shared
/// by the forward kinematics of every mechanism whose limbs end in a sphere about a point.
pub fn trilaterate(e: &[Vec3; 3], radius: f64) -> ForwardSolutions {
    let u = e[1] - e[0];
    let v = e[2] - e[0];
    let n = u.cross(&v);
    let n2 = n.norm_squared();
    let scale2 = u.norm_squared().max(v.norm_squared());
    if n2 <= 1e-24 * scale2 * scale2 || scale2 == 0.0 {
        return ForwardSolutions::Degenerate;
    }
    // x0 is the point of both radical planes (x·u = |u|²/2, x·v = |v|²/2) in the plane of u and v.
    let x0 = (u.norm_squared() / 2.0 * v.cross(&n) + v.norm_squared() / 2.0 * n.cross(&u)) / n2;
    let rest = radius * radius - x0.norm_squared();
    if rest < -1e-12 * radius * radius {
        return ForwardSolutions::None;
    }
    let s = rest.max(0.0).sqrt();
    let nu = n / n2.sqrt();
    let centre = e[0] + x0;
    if s == 0.0 {
        return ForwardSolutions::Points(vec![centre]);
    }
    let mut pts = vec![centre + s * nu, centre - s * nu];
    pts.sort_by(|p, q| p.z.total_cmp(&q.z));
    ForwardSolutions::Points(pts)
}
