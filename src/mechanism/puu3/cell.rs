//! The 3-PUU's cell test for the hierarchical evaluator (`crate::hierarchy`): whether every
//! point of a ball gets the same verdict from the per-point test
//! ([`crate::mechanism::puu3::kinematics::feasible_link_dirs`]), proven with exact ranges of the
//! limb's terms over the ball instead of the near test's first-order distances.
//!
//! For limb i, with L = p − (a_i − b_i), the axial part a = d_i0·L and the perpendicular part
//! L_⊥ (ρ = |L_⊥|), the IK is d = a − σ√(l² − ρ²) and l·l_i0 = L_⊥ + σ√(l² − ρ²)·d_i0. Over a
//! ball of radius r, a and ρ are 1-Lipschitz (a ∈ a₀ ± r, ρ ∈ [ρ₀ − r, ρ₀ + r]) and √(l² − ρ²)
//! is decreasing in ρ, so every constraint's function is bounded by interval sums of these
//! exact ranges:
//! - reach: ρ ≤ l (the cylinder of radius l about the rail);
//! - stroke: d ∈ [a₀ − r − σ⁺√, a₀ + r − σ⁻√], the root's range taken at ρ's ends;
//! - cone j: l·n·l_i0 = n_⊥·L_⊥ + σ(n·d_i0)√(l² − ρ²), with n_⊥ = n − (n·d_i0)d_i0 and
//!   n_⊥·L_⊥ ∈ n_⊥·L_⊥₀ ± r|n_⊥|.
//!
//! Each comparison keeps a margin of [`CELL_TOLERANCE`] of the limb's scale (l + |L₀| + r),
//! which covers the f64 rounding of the per-point test: the discriminant it takes the root of
//! is then at least that margin times l, so the root's rounding stays far below the margin.

use crate::mechanism::puu3::kinematics::{leg_terms, FailReason, Limb, Puu3, Vec3};

/// The relative margin (of a limb's length scale) by which every bound must clear a
/// constraint's limit before a cell is settled: far above f64's rounding of the per-point test
/// (about 1e-15 of the scale, 1e-11 for the stroke where the discriminant is smallest).
pub const CELL_TOLERANCE: f64 = 1e-8;

/// [`crate::kernel::VoxelKernel::settle_limb`] for one 3-PUU limb: `Some(0)` where every point
/// within `radius` of `centre` passes the limb's constraints, `Some(code)` where every such
/// point fails them with that first code, `None` when not proven.
// Each "proven" branch needs a comparison that holds, so that a NaN leaves the cell open: the
// negated comparisons are meant.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
#[inline(always)]
pub fn settle_limb(m: &Puu3, limb: &Limb, centre: &Vec3, radius: f64) -> Option<u8> {
    let (leg, along, _) = leg_terms(m, limb, centre);
    let perp = leg - along * limb.rail_dir;
    let rho = perp.norm();
    let l = m.link;
    let tol = CELL_TOLERANCE * (l + leg.norm() + radius);
    // Reach: ρ ≤ l over the whole ball, or ρ > l over it.
    let (rho_lo, rho_hi) = ((rho - radius).max(0.0), rho + radius);
    if rho_lo > l + tol {
        return Some(FailReason::NoIk as u8);
    }
    if !(rho_hi < l - tol) {
        return None;
    }
    // √(l² − ρ²) over the ball: at least (l − ρ_hi)(l + ρ_hi) > tol·l under the root.
    let root_lo = ((l - rho_hi) * (l + rho_hi)).sqrt();
    let root_hi = ((l - rho_lo) * (l + rho_lo)).sqrt();
    let (a_lo, a_hi) = (along - radius, along + radius);
    let (d_lo, d_hi) = if limb.branch > 0.0 {
        (a_lo - root_hi, a_hi - root_lo)
    } else {
        (a_lo + root_lo, a_hi + root_hi)
    };
    let half = m.half_stroke;
    if d_hi < -half - tol {
        return Some(FailReason::StrokeLow as u8);
    }
    if !(d_lo > -half + tol) {
        return None;
    }
    if d_lo > half + tol {
        return Some(FailReason::StrokeHigh as u8);
    }
    if !(d_hi < half - tol) {
        return None;
    }
    // The cone tests |n·l_i0| ≤ sin η, in units of l.
    let sin_l = m.sin_cone * l;
    for (n, reason) in [
        (&limb.cone_normal1, FailReason::ConeAxis1),
        (&limb.cone_normal2, FailReason::ConeAxis2),
    ] {
        let along_n = n.dot(&limb.rail_dir);
        let n_perp = n - along_n * limb.rail_dir;
        let spread = radius * n_perp.norm();
        let lin = n_perp.dot(&perp);
        let t = limb.branch * along_n;
        let (t_lo, t_hi) = if t >= 0.0 {
            (t * root_lo, t * root_hi)
        } else {
            (t * root_hi, t * root_lo)
        };
        let (x_lo, x_hi) = (lin - spread + t_lo, lin + spread + t_hi);
        if x_lo > sin_l + tol || x_hi < -sin_l - tol {
            return Some(reason as u8);
        }
        if !(x_hi < sin_l - tol && x_lo > -sin_l + tol) {
            return None;
        }
    }
    Some(0)
}

/// [`crate::kernel::VoxelKernel::settle_cell`] for the 3-PUU: the limbs in their order, each
/// settled over the ball ([`settle_limb`]) before the next counts.
#[inline(always)]
pub fn settle_cell(
    m: &Puu3,
    centre: &Vec3,
    radius: f64,
) -> Option<Result<(), crate::kernel::Failure>> {
    for (k, limb) in m.limbs.iter().enumerate() {
        match settle_limb(m, limb, centre, radius)? {
            0 => {}
            code => {
                return Some(Err(crate::kernel::Failure {
                    code,
                    limb: k as u8,
                }))
            }
        }
    }
    Some(Ok(()))
}
