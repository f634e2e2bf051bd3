//! What the rest of dexmap needs of a mechanism's model: [`Model`] (its reference pose,
//! provable box, per-point test, constraint margins and `ik`/`fk` reports) and, point by point,
//! [`VoxelKernel`], which the CPU voxel loop (`crate::cpu`) is generic over. Each mechanism
//! implements both in its folder (`crate::mechanism::puu3`, `crate::mechanism::rotary_delta`);
//! `crate::mechanism::Mechanism` dispatches to them. It sits below the mechanisms and the
//! evaluators, so that a mechanism's model does not depend on the evaluator.

use crate::geometry::Vec3;
use crate::mechanism::report::{FkReport, IkLines, IkReport};
use crate::workspace::Aabb;

/// The bit of a near-test mask that says the failing constraint is beyond reach: the voxel's
/// share is 0, whatever else was flagged.
pub const FAR_FAILURE: u32 = 1 << 31;

/// The code of the first reason of every mechanism, "no IK solution" (`no_ik`): what a point
/// that no limb configuration reaches fails with, and what a design that cannot be assembled
/// gives every point.
pub const NO_IK: u8 = 1;

/// A mechanism's kinematic model, as every evaluator and report takes it.
pub trait Model: Sync {
    /// Whether the reference pose can be assembled (reported as `assembled`).
    fn assembled(&self) -> bool;
    /// Whether the constraints of a point are defined for this design: the 3-PUU's only where
    /// its home pose can be assembled (they fix the cone planes there), so that a 3-PUU that
    /// cannot be assembled has an empty workspace; the rotary delta's always (they do not
    /// depend on its reference pose: seen, designs whose reference pose cannot be assembled
    /// were reported empty with feasible points).
    fn defined(&self) -> bool;
    /// A pose known to be feasible (the home pose), where there is one.
    fn home(&self) -> Option<Vec3>;
    /// Whether the workspace is mirror symmetric under y → −y, limb 1 lying in the plane y = 0
    /// and limbs 2 and 3 trading places (`crate::symmetry`).
    fn mirror_y(&self) -> bool;
    /// The provable box of the workspace, or None when it is empty for certain.
    fn workspace_box(&self) -> Option<Aabb>;
    /// The feasibility test and 1/κ at one point: Ok(1/κ) or the failing reason's code.
    fn evaluate_point(&self, p: &Vec3) -> Result<f64, u8>;
    /// Signed, dimensionless margins of every constraint at p (positive is satisfied), for
    /// telling a voxel within rounding of a limit.
    fn constraint_margins(&self, p: &Vec3) -> Vec<f64>;
    /// What `dexmap ik` reports at p.
    fn ik_report(&self, p: &Vec3) -> IkReport;
    /// The text `dexmap ik` prints of one of this model's reports, beyond the shared lines.
    fn ik_lines(&self, report: &IkReport) -> IkLines;
    /// What `dexmap fk` reports of actuator values (the mechanism's `fk_flag`).
    fn fk_report(&self, input: [f64; 3]) -> FkReport;
}

/// Why a point fails: the first failing reason's code (1-based), and the limb it failed on (0, 1
/// or 2; 3 for a test of the whole point, after every limb passed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Failure {
    pub code: u8,
    pub limb: u8,
}

/// The reason the mirror twin of a point that fails with `f` has (`crate::symmetry`): the mirror
/// y → −y trades limbs 2 and 3, so the twin's limbs are tested in the order 1, 3, 2. Where limb
/// 1 fails, or limb 3, or the whole point, the twin fails alike; where limb 2 fails (limb 1
/// passing), the twin fails on limb 3 first if limb 3 fails at all: `limb_code` says.
#[inline(always)]
pub fn twin_code(f: Failure, limb_code: impl FnOnce() -> u8) -> u8 {
    if f.limb != 1 {
        return f.code;
    }
    match limb_code() {
        0 => f.code,
        third => third,
    }
}

/// What the voxel loop needs of a mechanism: the per-point test with its near test, the rows
/// whose 1/κ is taken, and the sub-voxel share of the error estimates.
pub trait VoxelKernel: Sync {
    /// The near test's constants for a voxel edge.
    type Near: Sync;
    /// What a feasible point keeps until its row's 1/κ are taken.
    type Rows: Copy;
    fn near_test(&self, h: f64) -> Self::Near;
    /// The constraints in order: the rows, or the first failure; with `NEAR`, the near flags
    /// in `near` (and `FAR_FAILURE` when the failing constraint is beyond the sub-points'
    /// reach).
    fn check<const NEAR: bool>(
        &self,
        p: &Vec3,
        t: &Self::Near,
        near: &mut u32,
    ) -> Result<Self::Rows, Failure>;
    /// 1/κ at each of `points`, one value each, in order; points known to pass every constraint
    /// (a region's centres, a proven cell's quadrature nodes): bit for bit what [`Self::check`],
    /// [`Self::scaled_rows`] and [`crate::condition::inverse_condition`] give there, without the
    /// tests (meaningless at a point that fails). Both mechanisms take their IK in lanes
    /// ([`crate::condition::inverse_conditions_in_lanes`]).
    fn feasible_inverse_conditions(&self, points: &[Vec3], emit: impl FnMut(f64));
    /// One limb's constraints at p alone: 0 where they hold, else the first failing code (for
    /// [`twin_code`]).
    fn limb_code(&self, p: &Vec3, limb: usize) -> u8;
    /// The rows of the scaled Jacobian, whose 1/κ is the point's.
    fn scaled_rows(&self, rows: &Self::Rows) -> [Vec3; 3];
    /// The share of the flagged voxel's sub-points that are feasible and, with `twin`, that of
    /// its mirror twin's (brought back: `crate::mechanism::puu3::subvoxel::sub_offset_mirrored`; else the second
    /// is the first), what depends only on the centre found once for both.
    fn sub_voxel_fractions(
        &self,
        p: &Vec3,
        t: &Self::Near,
        near: u32,
        feasible: bool,
        twin: bool,
    ) -> (f64, f64);
    /// 1/κ where every limb reaches p (constraints aside), else 0.
    fn inverse_condition_unconstrained(&self, p: &Vec3) -> f64;
    /// The cell test of the hierarchical evaluator (`crate::hierarchy`): what [`Self::check`]
    /// gives at every point within `radius` of `centre`, where it is proven to be the same
    /// there. `Some(Ok(()))`: every such point passes every constraint; `Some(Err(f))`: every
    /// such point fails, and its first failure is `f` (the same code on the same limb), every
    /// constraint tested before it being proven to hold all over the ball; `None`: not
    /// proven. The proof is made in exact arithmetic with margins that cover the rounding of
    /// `check` in f64 (a point within about 1e-8 of the mechanism's scale from a constraint's
    /// surface is never settled), so it holds for `check` as computed, at points computed to
    /// within rounding of the ball. Wrongly settling is a bug; `None` only costs time.
    fn settle_cell(&self, centre: &Vec3, radius: f64) -> Option<Result<(), Failure>>;
    /// [`Self::limb_code`] proven the same at every point within `radius` of `centre`: `Some(0)`
    /// where the limb's constraints hold all over the ball, `Some(code)` where the limb fails
    /// everywhere there with that first code, `None` when not proven (for [`twin_code`] of a
    /// settled cell).
    fn settle_limb(&self, centre: &Vec3, radius: f64, limb: usize) -> Option<u8>;
}
