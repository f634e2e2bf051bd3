//! The rotary delta's provable workspace box: the support of every limb's reachable set along
//! the axes (the box a grid is laid over).

use super::kinematics::{DeltaLimb, RotaryDelta};
use crate::geometry::Vec3;

/// max over θ in [θ_lo, θ_hi] of A cos θ + B sin θ: at an end, or at the peak atan2(B, A).
fn sinusoid_max(a: f64, b: f64, lo: f64, hi: f64) -> f64 {
    let mut best = (a * lo.cos() + b * lo.sin()).max(a * hi.cos() + b * hi.sin());
    let rho = (a * a + b * b).sqrt();
    if rho > 0.0 {
        let peak = b.atan2(a);
        for k in -2..=2 {
            let t = peak + f64::from(k) * std::f64::consts::TAU;
            if (lo..=hi).contains(&t) {
                best = best.max(rho);
            }
        }
    }
    best
}

/// The provable box of a rotary delta's workspace (None when it is empty): every feasible
/// point is p = (R − r)u_i + L a_i(θ_i) + ℓ f_i with θ_i within its limits and |f_i·t_i| ≤ sin η,
/// whose support along e is (R − r)u_i·e + L max_θ(cos θ u_i·e − sin θ e_z) + ℓ max_f f·e, the
/// last |e| when |e·t_i| ≤ sin η, else sin η |e·t_i| + cos η |e − (e·t_i)t_i|. The box is the
/// intersection of the three limbs' boxes along ±x, ±y, ±z.
pub fn workspace_box(m: &RotaryDelta) -> Option<crate::workspace::Aabb> {
    let eta = m.params.ball.to_radians();
    let (sin_eta, cos_eta) = (eta.sin(), eta.cos());
    let mut bbox = crate::workspace::Aabb {
        min: [f64::NEG_INFINITY; 3],
        max: [f64::INFINITY; 3],
    };
    let support = |limb: &DeltaLimb, e: &Vec3| {
        let along_t = e.dot(&limb.tangent);
        let forearm = if along_t.abs() <= sin_eta {
            1.0
        } else {
            sin_eta * along_t.abs() + cos_eta * (e - along_t * limb.tangent).norm()
        };
        -limb.offset.dot(e)
            + m.arm * sinusoid_max(limb.radial.dot(e), -e.z, m.angle_min, m.angle_max)
            + m.forearm * forearm
    };
    for limb in &m.limbs {
        for k in 0..3 {
            let mut axis = Vec3::zeros();
            axis[k] = 1.0;
            bbox.max[k] = bbox.max[k].min(support(limb, &axis));
            bbox.min[k] = bbox.min[k].max(-support(limb, &-axis));
        }
    }
    (!bbox.is_empty()).then_some(bbox)
}
