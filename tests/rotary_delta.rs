//! The rotary delta's f64 reference: IK/FK round trips on the working branch, the Jacobian
//! against central differences of the IK, 1/κ against an SVD, the 120° and mirror symmetries of
//! the workspace, the provable box against dense random sampling, the near test at the branch
//! seam and its cost, and the model's worked numbers. (What every mechanism must pass, the near
//! test's exactness and the error estimates' calibration included, is in tests/conformance.rs.)

use approx::assert_relative_eq;
use dexmap::design::{preset, Design};
use dexmap::evaluate::evaluate;
use dexmap::kinematics::{inverse_condition, ForwardSolutions, Vec3};
use dexmap::mechanism::rotary_delta::{
    evaluate_point, forward_kinematics, inverse_kinematics, inverse_kinematics_all, jacobian,
    scaled_jacobian_rows, workspace_box, DeltaNear, DeltaParams, RotaryDelta, ANGLE_HIGH,
    ANGLE_LOW, BALL_JOINT, NO_IK, UPPER_MODE,
};
use dexmap::regions::RegionSpec;
use nalgebra::{DMatrix, Matrix3};
use proptest::prelude::*;

mod common;
use common::Rng;

use common::random_delta;

fn model(d: &Design) -> RotaryDelta {
    RotaryDelta::new(&DeltaParams::of(d))
}

fn any_delta() -> impl Strategy<Value = Design> {
    any::<u64>().prop_map(|seed| random_delta(&mut Rng(seed)))
}

/// A point around the reference pose, within ±(0.6 L, 0.6 L, 0.4 L).
fn near_reference(m: &RotaryDelta, offset: (f64, f64, f64)) -> Option<Vec3> {
    let home = m.home?;
    Some(home + m.arm * Vec3::new(0.6 * offset.0, 0.6 * offset.1, 0.4 * offset.2))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// FK(IK(p)) = p and IK(FK(θ)) = θ on the working branch, below the base.
    #[test]
    fn fk_of_ik_is_the_identity(d in any_delta(), o in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)) {
        let m = model(&d);
        let Some(p) = near_reference(&m, o) else { return Ok(()) };
        let poses = inverse_kinematics_all(&m, &p);
        prop_assume!(poses.iter().all(Option::is_some));
        let angles = poses.map(|q| q.unwrap().angle());
        let sols = match forward_kinematics(&m, angles) {
            ForwardSolutions::Points(s) => s,
            other => return Err(TestCaseError::fail(format!("FK found {other:?}"))),
        };
        let closest = sols.iter().map(|s| (s - p).norm()).fold(f64::INFINITY, f64::min);
        prop_assert!(closest <= 1e-9 * m.forearm, "p {p:?} not among {sols:?}");
        // Below the three sphere centres the point is the lower solution: the working one.
        let lowest_centre = m.limbs.iter().zip(angles)
            .map(|(l, t)| (-l.offset + m.arm * (t.cos() * l.radial - t.sin() * Vec3::z())).z)
            .fold(f64::INFINITY, f64::min);
        if p.z < lowest_centre - 1e-6 * m.forearm {
            let w = sols[0];
            prop_assert!((w - p).norm() <= 1e-9 * m.forearm);
            let back = inverse_kinematics_all(&m, &w).map(|q| q.unwrap().angle());
            for i in 0..3 {
                prop_assert!((back[i] - angles[i]).abs() <= 1e-9, "limb {i}: {} vs {}", back[i], angles[i]);
            }
        }
    }

    /// The rows f_i/c_i of J are the gradients of θ_i(p) (central differences of the IK).
    #[test]
    fn jacobian_matches_central_differences(d in any_delta(), o in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)) {
        let m = model(&d);
        let Some(p) = near_reference(&m, o) else { return Ok(()) };
        let poses = inverse_kinematics_all(&m, &p);
        prop_assume!(poses.iter().all(Option::is_some));
        let poses = poses.map(Option::unwrap);
        prop_assume!(poses.iter().all(|q| q.c.abs() > 1e-2));
        prop_assume!(p.z.abs() > 1e-3 * m.arm + 0.0 && (p + m.limbs[0].offset).z.abs() > 1e-3 * m.arm);
        let j = jacobian(&m, &poses).unwrap();
        let h = 1e-6 * m.arm;
        for k in 0..3 {
            let mut e = Vec3::zeros();
            e[k] = h;
            let plus = inverse_kinematics_all(&m, &(p + e));
            let minus = inverse_kinematics_all(&m, &(p - e));
            prop_assume!(plus.iter().chain(&minus).all(Option::is_some));
            for i in 0..3 {
                let fd = (plus[i].unwrap().angle() - minus[i].unwrap().angle()) / (2.0 * h);
                let tol = 1e-5 * j.row(i).norm() + 1e-9;
                prop_assert!((fd - j[(i, k)]).abs() <= tol, "J[{i},{k}] = {} vs {fd}", j[(i, k)]);
            }
        }
    }

    /// 1/κ from the scaled rows equals σ_min/σ_max of J from an SVD.
    #[test]
    fn inverse_condition_matches_svd(d in any_delta(), o in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)) {
        let m = model(&d);
        let Some(p) = near_reference(&m, o) else { return Ok(()) };
        let poses = inverse_kinematics_all(&m, &p);
        prop_assume!(poses.iter().all(Option::is_some));
        let poses = poses.map(Option::unwrap);
        prop_assume!(poses.iter().all(|q| q.c != 0.0));
        let rows = scaled_jacobian_rows(&poses.map(|q| (q.forearm_dir, q.c)));
        let j: Matrix3<f64> = jacobian(&m, &poses).unwrap();
        let sv = DMatrix::from_iterator(3, 3, j.iter().cloned()).singular_values();
        let expected = sv.min() / sv.max();
        prop_assert!((inverse_condition(&rows) - expected).abs() <= 1e-9, "{} vs {expected}", inverse_condition(&rows));
    }
}

/// The model's worked case: the preset's reference pose is on the z axis, every arm at 22.5°,
/// every forearm in its arm's plane, and feasible.
#[test]
fn the_preset_reference_pose_is_feasible_and_central() {
    let m = model(&preset("rotary-delta").unwrap());
    let home = m
        .home
        .expect("the preset is assembled on the working branch");
    assert_relative_eq!(home.x, 0.0, epsilon = 1e-9);
    assert_relative_eq!(home.y, 0.0, epsilon = 1e-9);
    // |(R − r) − L cos 22.5°, L sin 22.5° + z| = ℓ in the arm's plane.
    let t = 22.5f64.to_radians();
    let radial = 150.0 + 300.0 * t.cos();
    let expected_z = -(300.0 * t.sin()) - (800.0f64 * 800.0 - radial * radial).sqrt();
    assert_relative_eq!(home.z, expected_z, epsilon = 1e-9);
    for limb in &m.limbs {
        let pose = inverse_kinematics(&m, limb, &home).unwrap();
        assert_relative_eq!(pose.angle(), t, epsilon = 1e-12);
        assert_relative_eq!(pose.forearm_dir.dot(&limb.tangent), 0.0, epsilon = 1e-12);
    }
    assert!(evaluate_point(&m, &home).is_ok());
}

/// Seen when tried as a new user: the preset's workspace had a second piece above the base
/// (3190 of its 9128 voxels at res 64, 35 % of V), whose points the arms reach on the working
/// branch with every constraint met, but as the upper of the two FK solutions of those angles:
/// `ik --p 0,0,500` said feasible with every arm at 45.67°, and `fk` of those angles gave
/// z = −929.2 as the working pose. Such a point fails as `upper_mode`.
#[test]
fn a_point_of_the_upper_assembly_mode_is_not_in_the_workspace() {
    let m = model(&preset("rotary-delta").unwrap());
    let p = Vec3::new(0.0, 0.0, 500.0);
    let poses = inverse_kinematics_all(&m, &p).map(Option::unwrap);
    for q in &poses {
        assert_relative_eq!(q.angle().to_degrees(), 45.674269292, epsilon = 1e-6);
    }
    assert_eq!(evaluate_point(&m, &p), Err(UPPER_MODE));
    let ForwardSolutions::Points(sols) = forward_kinematics(&m, poses.map(|q| q.angle())) else {
        panic!("two FK solutions expected");
    };
    assert_relative_eq!(sols[0].z, -929.227407990, epsilon = 1e-6);
    assert_relative_eq!(sols[1].z, 500.0, epsilon = 1e-6);
    // The whole workspace is below the base now, at res 64 as in the report.
    let e = evaluate(
        &dexmap::backend::Backend::Cpu,
        &[preset("rotary-delta").unwrap()],
        64,
        &[],
        &RegionSpec::default(),
    )
    .unwrap()
    .remove(0);
    assert_eq!(e.feasible_voxels, 9128 - 3190);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Every feasible point is the working (lower) FK solution of its own arm angles, the
    /// round trip of docs/model-rotary-delta.md §6, over random designs and points of their
    /// boxes; and a point that passes every limb but is the upper solution fails as
    /// `upper_mode`.
    #[test]
    fn every_feasible_point_is_the_working_solution_of_its_angles(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let m = model(&random_delta(&mut rng));
        let Some(b) = workspace_box(&m) else { return Ok(()) };
        for _ in 0..400 {
            let p = Vec3::new(
                rng.range(b.min[0], b.max[0]),
                rng.range(b.min[1], b.max[1]),
                rng.range(b.min[2], b.max[2]),
            );
            let here = evaluate_point(&m, &p);
            let poses = inverse_kinematics_all(&m, &p);
            if poses.iter().any(Option::is_none) || !matches!(here, Ok(_) | Err(UPPER_MODE)) {
                continue;
            }
            let angles = poses.map(|q| q.unwrap().angle());
            let ForwardSolutions::Points(sols) = forward_kinematics(&m, angles) else { continue };
            // Clear of the singularity, where the two solutions meet.
            if (sols[0] - sols[1]).norm() < 1e-6 * m.forearm {
                continue;
            }
            let is_lower = (sols[0] - p).norm() <= 1e-7 * m.forearm;
            prop_assert_eq!(here.is_ok(), is_lower, "p {:?}: {:?}, FK {:?}", p, here, sols);
        }
    }
}

/// Each reason is what the point breaks: far away nothing reaches, an arm pushed past its
/// limits fails low or high, and a point far to the side fails the ball joints.
#[test]
fn reasons_name_the_constraint_that_fails() {
    let m = model(&preset("rotary-delta").unwrap());
    let home = m.home.unwrap();
    assert_eq!(
        evaluate_point(&m, &Vec3::new(0.0, 0.0, -5000.0)),
        Err(NO_IK)
    );
    // Straight up from home the arms must rise: past θ_min = −45°.
    let mut low = None;
    let mut high = None;
    for k in 1..400 {
        let z = f64::from(k) * 5.0;
        if low.is_none() && evaluate_point(&m, &(home + Vec3::new(0.0, 0.0, z))) == Err(ANGLE_LOW) {
            low = Some(z);
        }
        if high.is_none() && evaluate_point(&m, &(home - Vec3::new(0.0, 0.0, z))) == Err(ANGLE_HIGH)
        {
            high = Some(z);
        }
    }
    assert!(low.is_some() && high.is_some(), "{low:?} {high:?}");
    // Sideways along limb 1's shoulder axis (y): |p·t_1| grows until the ball joints stop it,
    // unless another limb's reach or angle goes first.
    let reasons: Vec<u8> = (1..400)
        .filter_map(|k| evaluate_point(&m, &(home + Vec3::new(0.0, f64::from(k) * 5.0, 0.0))).err())
        .collect();
    assert!(reasons.contains(&BALL_JOINT), "{reasons:?}");
}

/// The workspace is symmetric under rotations of 120° about z (the limbs trade places) and
/// under y → −y (limbs 2 and 3 trade places): the same points are feasible, with the same 1/κ.
#[test]
fn workspace_has_the_120_degree_and_mirror_symmetries() {
    let mut rng = Rng(0xde17a);
    let rot = nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), 120f64.to_radians());
    for _ in 0..8 {
        let d = random_delta(&mut rng);
        let m = model(&d);
        let Some(b) = workspace_box(&m) else { continue };
        let mut feasible = 0;
        for _ in 0..3000 {
            let p = Vec3::new(
                rng.range(b.min[0], b.max[0]),
                rng.range(b.min[1], b.max[1]),
                rng.range(b.min[2], b.max[2]),
            );
            let here = evaluate_point(&m, &p);
            let margins_ok = |q: &Vec3| {
                dexmap::mechanism::rotary_delta::all_margins(&m, q)
                    .iter()
                    .all(|v| v.abs() > 1e-9)
            };
            if !margins_ok(&p) {
                continue;
            }
            for image in [rot * p, Vec3::new(p.x, -p.y, p.z)] {
                if !margins_ok(&image) {
                    continue;
                }
                let there = evaluate_point(&m, &image);
                assert_eq!(here.is_ok(), there.is_ok(), "{p:?} vs {image:?}");
                if let (Ok(a), Ok(b)) = (here, there) {
                    assert!((a - b).abs() < 1e-9, "1/κ {a} vs {b}");
                }
            }
            feasible += usize::from(here.is_ok());
        }
        assert!(feasible > 0 || m.home.is_none(), "{d}: no feasible sample");
    }
}

/// Every feasible point of dense random sampling (over a region three times the box) lies in
/// the provable box.
#[test]
fn box_holds_every_feasible_point_sampled() {
    let mut rng = Rng(0xb0c5);
    for _ in 0..12 {
        let d = random_delta(&mut rng);
        let m = model(&d);
        let Some(b) = workspace_box(&m) else { continue };
        let ext = b.extent();
        let mut inside = 0;
        for _ in 0..40_000 {
            let p = Vec3::from_fn(|k, _| rng.range(b.min[k] - ext[k], b.max[k] + ext[k]));
            if evaluate_point(&m, &p).is_ok() {
                inside += 1;
                for k in 0..3 {
                    assert!(
                        p[k] >= b.min[k] - 1e-9 * ext[k] && p[k] <= b.max[k] + 1e-9 * ext[k],
                        "{d}: feasible {p:?} outside {b:?}"
                    );
                }
            }
        }
        assert!(inside > 0, "{d}: nothing feasible sampled");
    }
}

/// Few voxels cost the eight sub-point tests: at random points of random designs' boxes, for
/// voxels of 1/40 of the box, fewer than three per voxel the boundary cuts (the rest are failures
/// beyond the sub-points' reach). Each voxel is judged as tests/conformance.rs judges every
/// mechanism's: the near test flags every cut voxel, and a flagged voxel's share is exact.
#[test]
fn few_voxels_cost_the_eight_sub_point_tests() {
    let mut rng = Rng(0x5ab);
    let mut tally = common::near::Tally::default();
    for _ in 0..6 {
        let d = random_delta(&mut rng);
        let m = model(&d);
        let Some(b) = workspace_box(&m) else { continue };
        let h = b.extent().iter().cloned().fold(0.0, f64::max) / 40.0;
        let t = DeltaNear::new(&m, h);
        for _ in 0..20_000 {
            let p = Vec3::from_fn(|k, _| rng.range(b.min[k], b.max[k]));
            tally.judge(
                &common::near::rotary_delta(&m, &t, &p),
                false,
                &d.to_string(),
            );
        }
    }
    let (cut, tested) = (tally.cut, tally.tested);
    assert!(cut > 50, "only {cut} cut voxels sampled");
    assert!(
        tested < 3 * cut + 500,
        "{tested} voxels get sub-point tests for {cut} cut"
    );
}

/// Found by a review: at the branch seam p_z = 0 every working root jumps from θ to −θ at once,
/// so the assembly mode flips there with every limb still passing on both sides, which the
/// smooth bound of the mode's near test cannot see. A design of the default sweep grid (R/L 0.8,
/// r/L 0.2, ℓ/L 1.5) whose workspace holds a disc of the seam: every voxel the seam cuts is
/// flagged, and its share is the exact one.
#[test]
fn the_near_test_sees_the_mode_flip_at_the_branch_seam() {
    let d = Design::rotary_delta("seam", 240.0, 60.0, 300.0, 450.0, -60.0, 90.0, 30.0).unwrap();
    let m = model(&d);
    let above = Vec3::new(7.5, 26.7, 1.0);
    let below = Vec3::new(7.5, 26.7, -1.0);
    assert!(evaluate_point(&m, &above).is_ok());
    assert_eq!(evaluate_point(&m, &below), Err(UPPER_MODE));
    let mut rng = Rng(0x5ea4);
    let mut tally = common::near::Tally::default();
    for h in [5.0, 10.0, 20.0] {
        let t = DeltaNear::new(&m, h);
        for _ in 0..4000 {
            let p = Vec3::new(
                rng.range(-150.0, 150.0),
                rng.range(-150.0, 150.0),
                rng.range(-2.0 * h, 2.0 * h),
            );
            let v = common::near::rotary_delta(&m, &t, &p);
            tally.judge(&v, false, &format!("h {h}"));
        }
    }
    assert!(tally.cut > 100, "only {} cut voxels sampled", tally.cut);
}

/// The evaluation of the preset: a workspace with usable regions, error bars that are small at
/// res 64, and the fail counts of the delta's own reasons.
#[test]
fn the_preset_evaluates_end_to_end() {
    let d = preset("rotary-delta").unwrap();
    let m = &evaluate(
        &dexmap::backend::Backend::Cpu,
        std::slice::from_ref(&d),
        64,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap()[0];
    assert!(
        m.assembled && m.feasible_voxels > 5000,
        "{}",
        m.feasible_voxels
    );
    assert!(m.gdi > 0.2 && m.gdi < 1.0);
    assert!(m.errors.volume_rel < 0.02 && !m.under_resolved);
    assert!(m.regions.cylinder.volume > 0.0 && m.regions.cylinder.voxels > 0);
    let keys: Vec<&str> = m.fail_counts.keys().copied().collect();
    assert_eq!(
        keys,
        [
            "angle_high",
            "angle_low",
            "ball_joint",
            "no_ik",
            "upper_mode"
        ]
    );
    // V* is the cylinder the arms sweep, radius R + L = 500 mm, down to the lowest point; the
    // workspace stays within it (SUR 0.285 at res 64; 4.3 over the shoulders' prism).
    assert_relative_eq!(
        m.robot_size,
        std::f64::consts::PI * 500.0 * 500.0 * m.max_abs_z,
        max_relative = 1e-12
    );
    assert_relative_eq!(m.sur, m.volume / m.robot_size, max_relative = 1e-12);
    assert!(m.sur > 0.2 && m.sur < 0.4, "SUR {}", m.sur);
    assert!(m.sur + m.errors.sur < 1.0);
}

/// The rotary delta's robot size is the cylinder its arms sweep, V* = π (R + L)² max|p_z|, for
/// any design and in the evaluation's metrics (SUR = V/V*); the 3-PUU's stays the prism
/// (3√3/4) a² max|p_z|.
#[test]
fn robot_size_is_the_arms_cylinder() {
    let mut rng = Rng(0x5e7);
    let designs: Vec<Design> = (0..12).map(|_| random_delta(&mut rng)).collect();
    for d in &designs {
        let reach = d.value("base") + d.value("arm");
        let z = rng.range(10.0, 2000.0);
        assert_relative_eq!(
            dexmap::mechanism::robot_size(d, z),
            std::f64::consts::PI * reach * reach * z,
            max_relative = 1e-14
        );
    }
    let metrics = evaluate(
        &dexmap::backend::Backend::Cpu,
        &designs,
        16,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap();
    let mut with_workspace = 0;
    for (d, m) in designs.iter().zip(&metrics) {
        let reach = d.value("base") + d.value("arm");
        assert_relative_eq!(
            m.robot_size,
            std::f64::consts::PI * reach * reach * m.max_abs_z,
            max_relative = 1e-12
        );
        if m.feasible_voxels > 0 {
            with_workspace += 1;
            assert_relative_eq!(m.sur, m.volume / m.robot_size, max_relative = 1e-12);
        }
    }
    assert!(
        with_workspace >= 6,
        "{with_workspace} of 12 with a workspace"
    );
    let puu = preset("paper-max-volume").unwrap();
    let a = puu.value("a");
    assert_relative_eq!(
        dexmap::mechanism::robot_size(&puu, 3.0),
        3.0 * 3f64.sqrt() / 4.0 * a * a * 3.0,
        max_relative = 1e-14
    );
}

/// The workspace does not depend on the reference pose. Seen: a design whose reference pose
/// (every arm at mid-range) cannot be assembled was reported empty ("not_assembled" at every
/// point), though its points pass every constraint: 382 voxels at res 24, V ≈ 4.3·10⁷.
#[test]
fn a_design_whose_reference_pose_cannot_be_assembled_keeps_its_workspace() {
    let d = Design::rotary_delta(
        "unassembled",
        213.5239832181322,
        82.56463475455871,
        394.23392831767046,
        383.1346716738816,
        13.51323652393367,
        81.5625542306415,
        55.30030862590379,
    )
    .unwrap();
    let m = model(&d);
    assert!(m.reference.is_none(), "the reference pose is assembled");
    let mechanism = dexmap::mechanism::Mechanism::new(&d);
    assert!(!mechanism.assembled() && mechanism.defined());
    let e = dexmap::evaluate::evaluate_one(&dexmap::backend::Backend::Cpu, &mechanism, 24).unwrap();
    let grid = e.grid.expect("a grid is laid");
    // Every voxel centre by the point test: what the evaluation counts.
    let [nx, ny, nz] = grid.dims;
    let mut feasible = 0u64;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                feasible += u64::from(evaluate_point(&m, &grid.centre(i, j, k)).is_ok());
            }
        }
    }
    assert_eq!(e.sums.feasible, feasible);
    assert!(feasible > 300, "{feasible} feasible voxels");
    let metrics = evaluate(
        &dexmap::backend::Backend::Cpu,
        &[d],
        24,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap();
    assert!(!metrics[0].assembled && metrics[0].volume > 4e7 && metrics[0].gdi > 0.3);
    // `ik` (and Python's) at a point of it: feasible, the reference pose not assembled.
    let report = mechanism
        .model()
        .ik_report(&grid.centre(nx / 2, ny / 2, nz / 4));
    let inside = (0..nz)
        .flat_map(|k| (0..ny).flat_map(move |j| (0..nx).map(move |i| (i, j, k))))
        .map(|(i, j, k)| grid.centre(i, j, k))
        .find(|p| evaluate_point(&m, p).is_ok())
        .unwrap();
    let report_inside = mechanism.model().ik_report(&inside);
    assert!(!report.assembled && mechanism.defined());
    assert!(report_inside.point.is_ok());
}
