//! Integration tests of the f64 reference kinematics (docs/model.md §2–§5): IK/FK round trips, the
//! Jacobian against finite differences, 1/κ against an SVD, and the cone angles at the home pose.

use approx::assert_relative_eq;
use dexmap::design::Design;
use dexmap::kinematics::{
    cone_angles, evaluate_point, forward_kinematics, inverse_condition, inverse_kinematics_all,
    jacobian, scaled_jacobian_rows, FailReason, ForwardSolutions, LimbPose, Puu3, Vec3,
};
use nalgebra::{DMatrix, Matrix3};
use proptest::prelude::*;

/// A design over the ranges of the issue: ratios a/Δd, b/Δd ∈ [0.5, 4], l/Δd ∈ [1, 4],
/// α ∈ [0, 105]°, θ ∈ [-60, 60]°, Δd ∈ [0.5, 5], η = 20°.
fn any_design() -> impl Strategy<Value = Design> {
    (
        0.5f64..4.0,
        0.5f64..4.0,
        1.0f64..4.0,
        0.0f64..105.0,
        -60.0f64..60.0,
        0.5f64..5.0,
    )
        .prop_map(|(a, b, l, alpha, theta, stroke)| {
            Design::from_ratios("prop", a, b, l, alpha, theta, stroke, 20.0).unwrap()
        })
}

/// Like [`any_design`] but with b < a (b = frac · a), the paper's stiffness condition.
fn design_b_below_a() -> impl Strategy<Value = Design> {
    (
        0.5f64..4.0,
        0.05f64..0.95,
        1.0f64..4.0,
        0.0f64..105.0,
        -60.0f64..60.0,
        0.5f64..5.0,
    )
        .prop_map(|(a, frac, l, alpha, theta, stroke)| {
            Design::from_ratios("prop", a, frac * a, l, alpha, theta, stroke, 20.0).unwrap()
        })
}

/// The length scale of a design for absolute tolerances.
fn scale(d: &Design) -> f64 {
    d.value("l").max(d.value("a"))
}

/// The three IK solutions at p, or None when some limb cannot reach p.
fn ik_all(m: &Puu3, p: &Vec3) -> Option<[LimbPose; 3]> {
    let poses = inverse_kinematics_all(m, p);
    if poses.iter().any(Option::is_none) {
        return None;
    }
    Some(poses.map(Option::unwrap))
}

/// The sphere centres e_i = a_i - b_i + d_i d_i0 of the forward kinematics.
fn sphere_centres(m: &Puu3, d: [f64; 3]) -> [Vec3; 3] {
    std::array::from_fn(|i| m.limbs[i].rail_offset + d[i] * m.limbs[i].rail_dir)
}

/// c_i = l_i0 · d_i0 for each limb; σ_i c_i ≥ 0 on the IK branch, 0 at a singularity of J_q.
fn rail_cosines(m: &Puu3, poses: &[LimbPose; 3]) -> [f64; 3] {
    std::array::from_fn(|i| poses[i].link_dir.dot(&m.limbs[i].rail_dir))
}

/// σ_min/σ_max by nalgebra's Golub–Kahan SVD. A dynamic matrix is used on purpose: for a static
/// `Matrix3`, nalgebra switches to an eigen-decomposition of AᵀA (McAdams et al.), which loses
/// two small clustered singular values below ~sqrt(ε)·σ_max and is no reference there.
fn svd_inverse_condition(j: &Matrix3<f64>) -> f64 {
    let s = DMatrix::from_fn(3, 3, |r, c| j[(r, c)])
        .svd(false, false)
        .singular_values;
    s.min() / s.max()
}

fn rows_matrix(rows: &[Vec3; 3]) -> Matrix3<f64> {
    Matrix3::from_rows(&[
        rows[0].transpose(),
        rows[1].transpose(),
        rows[2].transpose(),
    ])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, max_global_rejects: 100_000, ..ProptestConfig::default() })]

    /// FK(IK(p)) = p: the IK displacements of a point near the home pose put p on all three
    /// spheres, so p is one of the FK solutions; it is the working (lower) one exactly when p lies
    /// below the plane of the sphere centres, and the upper one when above.
    #[test]
    fn fk_of_ik_returns_the_point(
        design in any_design(),
        offset in (-0.6f64..0.6, -0.6f64..0.6, -0.6f64..0.6),
    ) {
        let m = Puu3::new(&design);
        prop_assume!(m.home.is_some());
        let p = m.home.unwrap() + design.value("stroke") * Vec3::new(offset.0, offset.1, offset.2);
        let poses = ik_all(&m, &p);
        prop_assume!(poses.is_some());
        let poses = poses.unwrap();
        let d = poses.map(|q| q.d);
        let tol = 1e-12 * scale(&design) * 10.0;
        let sols = match forward_kinematics(&m, d) {
            ForwardSolutions::Points(v) => v,
            other => {
                return Err(TestCaseError::fail(format!("FK of IK({p:?}) = {d:?} gave {other:?}")));
            }
        };
        // Skip near-tangent configurations, where the FK root is ill-conditioned.
        prop_assume!(sols.len() == 2 && (sols[1] - sols[0]).norm() > 1e-3 * design.value("l"));
        prop_assert!(sols[0].z <= sols[1].z, "solutions not sorted by z: {sols:?}");
        let nearest = sols.iter().map(|s| (s - p).norm()).fold(f64::INFINITY, f64::min);
        prop_assert!(nearest <= tol, "p = {p:?} not among FK solutions {sols:?} (off by {nearest:e})");

        // Which side of the plane of centres p lies on decides which solution it must be.
        let e = sphere_centres(&m, d);
        let mut n = (e[1] - e[0]).cross(&(e[2] - e[0])).normalize();
        if n.z < 0.0 {
            n = -n;
        }
        let height = (p - e[0]).dot(&n) * n.z; // sign of (p_z − mirror_z) / 2
        prop_assume!(height.abs() > 1e-6 * design.value("l"));
        let expected = if height < 0.0 { sols[0] } else { sols[1] };
        prop_assert!((expected - p).norm() <= tol,
            "p = {p:?} (height {height:e}) should be solution {} of {sols:?}",
            if height < 0.0 { "0 (working)" } else { "1 (upper)" });
        if height < 0.0 {
            let w = forward_kinematics(&m, d).working().unwrap();
            prop_assert!((w - p).norm() <= tol, "working {w:?} != p {p:?}");
        }
    }

    /// IK(FK(d)) = d: for d in the stroke cube, the IK at the working FK solution gives d back,
    /// wherever that solution lies on the IK's branch (σ_i l_i0·d_i0 > 0: the negative root where
    /// σ_i = +1).
    #[test]
    fn ik_of_fk_returns_the_displacements(
        design in design_b_below_a(),
        u in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
    ) {
        let m = Puu3::new(&design);
        prop_assume!(m.home.is_some());
        let d = [u.0 * m.half_stroke, u.1 * m.half_stroke, u.2 * m.half_stroke];
        let sols = match forward_kinematics(&m, d) {
            ForwardSolutions::Points(v) => v,
            _ => return Err(TestCaseError::reject("FK has no isolated solution")),
        };
        prop_assume!(sols.len() == 2 && (sols[1] - sols[0]).norm() > 1e-3 * design.value("l"));
        let w = sols[0];
        // The working solution must lie on all three spheres.
        for (i, e) in sphere_centres(&m, d).iter().enumerate() {
            let r = (w - e).norm();
            prop_assert!((r - design.value("l")).abs() <= 1e-12 * scale(&design) * 10.0,
                "limb {i}: |p - e_i| = {r} != l = {}", design.value("l"));
        }
        // On the IK branch only where every link points to its branch's side of the rail.
        let on_branch = (0..3).all(|i| {
            m.limbs[i].branch * (w - sphere_centres(&m, d)[i]).dot(&m.limbs[i].rail_dir)
                > 1e-3 * design.value("l")
        });
        prop_assume!(on_branch);
        let poses = ik_all(&m, &w);
        prop_assert!(poses.is_some(), "IK fails at FK solution {w:?} of {d:?}");
        let poses = poses.unwrap();
        let c = rail_cosines(&m, &poses);
        for i in 0..3 {
            // The IK root loses accuracy as c_i = sqrt(disc)/l → 0.
            let tol = 1e-11 * scale(&design) / c[i].abs().min(1.0);
            prop_assert!((poses[i].d - d[i]).abs() <= tol,
                "limb {i}: IK gives d = {} for FK input {} (c = {})", poses[i].d, d[i], c[i]);
        }
    }

    /// The Jacobian J = J_q⁻¹ J_x equals dq/dp of the IK, by central finite differences: row i
    /// is ∂d_i/∂p.
    #[test]
    fn jacobian_matches_finite_differences_of_ik(
        design in any_design(),
        offset in (-0.6f64..0.6, -0.6f64..0.6, -0.6f64..0.6),
    ) {
        let m = Puu3::new(&design);
        prop_assume!(m.home.is_some());
        let p = m.home.unwrap() + design.value("stroke") * Vec3::new(offset.0, offset.1, offset.2);
        let poses = ik_all(&m, &p);
        prop_assume!(poses.is_some());
        let poses = poses.unwrap();
        // Stay away from c_i = 0, where J blows up and the IK is not differentiable.
        prop_assume!(rail_cosines(&m, &poses).iter().all(|&c| c > 0.05));
        let j = jacobian(&m, &poses);
        prop_assert!(j.is_some());
        let j = j.unwrap();
        let h = 1e-6 * design.value("l");
        let mut fd = Matrix3::zeros();
        for k in 0..3 {
            let mut step = Vec3::zeros();
            step[k] = h;
            let plus = ik_all(&m, &(p + step));
            let minus = ik_all(&m, &(p - step));
            prop_assume!(plus.is_some() && minus.is_some());
            let (plus, minus) = (plus.unwrap(), minus.unwrap());
            for i in 0..3 {
                fd[(i, k)] = (plus[i].d - minus[i].d) / (2.0 * h);
            }
        }
        let size = j.abs().max();
        for i in 0..3 {
            for k in 0..3 {
                prop_assert!((j[(i, k)] - fd[(i, k)]).abs() <= 1e-6 * size,
                    "J[{i},{k}] = {} but finite difference gives {}\nJ = {j}\nFD = {fd}",
                    j[(i, k)], fd[(i, k)]);
            }
        }
    }

    /// 1/κ from the closed form on the scaled rows c1c2c3·J equals σ_min/σ_max of the unscaled
    /// Jacobian by nalgebra's SVD, and `evaluate_point` reports the same value at feasible points.
    #[test]
    fn inverse_condition_matches_svd_at_random_poses(
        design in any_design(),
        offset in (-0.6f64..0.6, -0.6f64..0.6, -0.6f64..0.6),
    ) {
        let m = Puu3::new(&design);
        prop_assume!(m.home.is_some());
        let p = m.home.unwrap() + design.value("stroke") * Vec3::new(offset.0, offset.1, offset.2);
        let poses = ik_all(&m, &p);
        prop_assume!(poses.is_some());
        let poses = poses.unwrap();
        prop_assume!(rail_cosines(&m, &poses).iter().all(|&c| c.abs() > 1e-3));
        let j = jacobian(&m, &poses).unwrap();
        let expected = svd_inverse_condition(&j);
        let link_dirs = poses.map(|q| q.link_dir);
        let got = inverse_condition(&scaled_jacobian_rows(&m, &link_dirs));
        prop_assert!((0.0..=1.0).contains(&got), "1/κ = {got} outside [0, 1]");
        prop_assert!((got - expected).abs() <= 1e-9 * expected + 1e-13,
            "1/κ = {got}, SVD gives {expected}\nJ = {j}");
        if let Ok(v) = evaluate_point(&m, &p) {
            prop_assert_eq!(v, got);
        }
    }

    /// At the home pose every cone angle is zero, for any design (θ included): the cone normals
    /// are perpendicular to the home link direction, and where the home pose lies on the IK's
    /// branch, the IK at home gives d = 0, the link direction h_i, and zero cone angles, and the
    /// home pose is feasible.
    #[test]
    fn cone_angles_vanish_at_home(design in any_design()) {
        let m = Puu3::new(&design);
        prop_assume!(m.home.is_some());
        let home = m.home.unwrap();
        for limb in &m.limbs {
            let g = cone_angles(limb, &limb.home_dir);
            prop_assert!(g[0].abs() < 1e-12 && g[1].abs() < 1e-12, "cone angles at h: {g:?}");
            // h_i really is the unit link direction at the home pose with d_i = 0.
            let h = (home - limb.rail_offset) / design.value("l");
            prop_assert!((h - limb.home_dir).norm() < 1e-12);
            prop_assert!((h.norm() - 1.0).abs() < 1e-12);
        }
        let on_branch = m.limbs.iter().all(|limb| limb.home_dir.dot(&limb.rail_dir) > 1e-6);
        prop_assume!(on_branch);
        let poses = ik_all(&m, &home);
        prop_assert!(poses.is_some());
        let poses = poses.unwrap();
        for (limb, pose) in m.limbs.iter().zip(&poses) {
            prop_assert!(pose.d.abs() < 1e-9 * scale(&design), "d at home = {}", pose.d);
            prop_assert!((pose.link_dir - limb.home_dir).norm() < 1e-9);
            let g = cone_angles(limb, &pose.link_dir);
            prop_assert!(g[0].abs() < 1e-9 && g[1].abs() < 1e-9, "cone angles at home: {g:?}");
        }
        prop_assert!(evaluate_point(&m, &home).is_ok(), "home pose infeasible: {:?}",
            evaluate_point(&m, &home));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// The closed form of 1/κ matches the SVD over row sets of prescribed conditioning, down to
    /// 1/κ = 1e-12: R = U diag(σ) Vᵀ with random rotations U, V and σ = s·(1, 10^-x, 10^-y). The
    /// closed form takes λ_min from det(R)², and the triple product r_1·(r_2 × r_3) is accurate
    /// to about ε·|r_1||r_2||r_3| ≈ ε·σ_1³, so the relative tolerance grows as σ_1²/(σ_2σ_3);
    /// the absolute error stays below 1e-9 while σ_2/σ_1 ≥ 1e-5 (nearly collinear rows, σ_2
    /// below that, are outside this test).
    #[test]
    fn inverse_condition_matches_svd_over_conditioning(
        eu in (-3.2f64..3.2, -1.5f64..1.5, -3.2f64..3.2),
        ev in (-3.2f64..3.2, -1.5f64..1.5, -3.2f64..3.2),
        x in 0.0f64..5.0,
        y in 0.0f64..12.0,
        s in -3.0f64..3.0,
    ) {
        let u = nalgebra::Rotation3::from_euler_angles(eu.0, eu.1, eu.2);
        let v = nalgebra::Rotation3::from_euler_angles(ev.0, ev.1, ev.2);
        let scale = 10f64.powf(s);
        let sigma = Vec3::new(1.0, 10f64.powf(-x), 10f64.powf(-y));
        let m = u.matrix() * Matrix3::from_diagonal(&(scale * sigma)) * v.matrix().transpose();
        let rows = [m.row(0).transpose(), m.row(1).transpose(), m.row(2).transpose()];
        let got = inverse_condition(&rows);
        let expected = svd_inverse_condition(&m);
        prop_assert!((0.0..=1.0).contains(&got));
        let err = (got - expected).abs();
        let rel_tol = 1e-9 + 1e-15 / (sigma.y * sigma.z);
        prop_assert!(err <= rel_tol * expected + 1e-14 && err <= 1e-9,
            "1/κ = {got:e}, SVD gives {expected:e} (eu = {eu:?}, ev = {ev:?}, x = {x}, y = {y}, s = {s})");
    }
}

/// What docs/model.md §2 and §5 say about a point, computed from the design parameters alone (not
/// from the fields of `Puu3`): the slider displacements, and feasibility with the first
/// failing check in the documented order of `FailReason` (limb by limb: reach, stroke, cone axis
/// 1, cone axis 2), plus the smallest distance of any deciding quantity from its limit.
struct Oracle {
    d: [Option<f64>; 3],
    reason: Option<FailReason>,
    slack: f64,
}

fn oracle(design: &Design, p: &Vec3) -> Oracle {
    let (alpha, theta) = (
        design.value("alpha").to_radians(),
        design.value("theta").to_radians(),
    );
    let eta = design.value("cone").to_radians();
    let half = design.value("stroke") / 2.0;
    let l = design.value("l");
    let mut out = Oracle {
        d: [None; 3],
        reason: None,
        slack: f64::INFINITY,
    };
    let limb = |i: usize| {
        let phi = (i as f64 * 120.0).to_radians();
        let a_i = design.value("a") * Vec3::new(phi.cos(), phi.sin(), 0.0);
        let b_i = design.value("b") * Vec3::new((theta + phi).cos(), (theta + phi).sin(), 0.0);
        let d_i0 = Vec3::new(
            -alpha.cos() * phi.cos(),
            -alpha.cos() * phi.sin(),
            -alpha.sin(),
        );
        let t_i = Vec3::new(-phi.sin(), phi.cos(), 0.0);
        (a_i, b_i, d_i0, t_i)
    };
    // Home: at d = 0 the sphere centres a_i - b_i form an equilateral triangle around the z-axis.
    let (a1, b1, _, _) = limb(0);
    let home = Vec3::new(0.0, 0.0, -(l * l - (a1 - b1).norm_squared()).sqrt());
    let fail = |r: FailReason, out: &mut Oracle| {
        if out.reason.is_none() {
            out.reason = Some(r);
        }
    };
    for i in 0..3 {
        let (a_i, b_i, d_i0, t_i) = limb(i);
        let big_l = p + b_i - a_i;
        let disc = d_i0.dot(&big_l).powi(2) - big_l.dot(&big_l) + l * l;
        out.slack = out.slack.min(disc.abs() / (l * l));
        if disc < 0.0 {
            fail(FailReason::NoIk, &mut out);
            continue;
        }
        // docs/model.md §2: the root the home pose lies on, σ = sign(h·d_i0) (+1 where it is 0).
        let h = (home + b_i - a_i) / l;
        let sigma = if h.dot(&d_i0) < 0.0 { -1.0 } else { 1.0 };
        let d = d_i0.dot(&big_l) - sigma * disc.sqrt();
        out.d[i] = Some(d);
        out.slack = out
            .slack
            .min((d + half).abs() / l)
            .min((half - d).abs() / l);
        if d < -half {
            fail(FailReason::StrokeLow, &mut out);
        }
        if d > half {
            fail(FailReason::StrokeHigh, &mut out);
        }
        let dir = (big_l - d * d_i0) / l;
        let h = (home + b_i - a_i) / l;
        let z_cross_h = Vec3::z().cross(&h);
        let n1 = if z_cross_h.norm() < 1e-12 {
            t_i
        } else {
            z_cross_h.normalize()
        };
        let n2 = n1.cross(&h);
        let g1 = (n1.dot(&dir) / n1.norm()).asin();
        let g2 = (n2.dot(&dir) / n2.norm()).asin();
        out.slack = out
            .slack
            .min((eta - g1.abs()).abs())
            .min((eta - g2.abs()).abs());
        if g1.abs() > eta {
            fail(FailReason::ConeAxis1, &mut out);
        }
        if g2.abs() > eta {
            fail(FailReason::ConeAxis2, &mut out);
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, max_global_rejects: 100_000, ..ProptestConfig::default() })]

    /// `evaluate_point` and `inverse_kinematics_all` agree with an independent implementation of
    /// docs/model.md §2/§5 written from the design parameters: the same d_i and the same verdict
    /// (feasible, or the same first failing reason), except within rounding of a limit.
    #[test]
    fn evaluate_point_matches_the_model(
        design in design_b_below_a(),
        offset in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
    ) {
        let m = Puu3::new(&design);
        prop_assume!(m.home.is_some());
        let p = m.home.unwrap() + design.value("stroke") * Vec3::new(offset.0, offset.1, offset.2);
        let want = oracle(&design, &p);
        prop_assume!(want.slack > 1e-9);
        let poses = inverse_kinematics_all(&m, &p);
        for (i, (pose, d)) in poses.iter().zip(want.d).enumerate() {
            match (*pose, d) {
                (Some(q), Some(d)) => prop_assert!((q.d - d).abs() <= 1e-11 * scale(&design),
                    "limb {i}: d = {} but the model gives {d}", q.d),
                (None, None) => {}
                (got, d) => return Err(TestCaseError::fail(format!("limb {i}: {got:?} vs {d:?}"))),
            }
        }
        let got = evaluate_point(&m, &p);
        prop_assert_eq!(got.err(), want.reason, "at {:?} of {}", p, design);
    }
}

/// The home pose of the paper's max-volume design is p = (0, 0, -sqrt(l² - (a-b)²)) = -sqrt(60) ẑ,
/// and FK at mid-stroke returns it as the working solution, its mirror as the other.
#[test]
fn home_pose_of_paper_design() {
    let design = dexmap::design::preset("paper-max-volume").unwrap();
    let m = Puu3::new(&design);
    let home = m.home.unwrap();
    assert_relative_eq!(home, Vec3::new(0.0, 0.0, -(60f64).sqrt()), epsilon = 1e-12);
    match forward_kinematics(&m, [0.0; 3]) {
        ForwardSolutions::Points(v) => {
            assert_eq!(v.len(), 2);
            assert_relative_eq!(v[0], home, epsilon = 1e-12);
            assert_relative_eq!(v[1], -home, epsilon = 1e-12);
        }
        other => panic!("FK at d = 0 gave {other:?}"),
    }
}

/// FK reports no solution when the spheres cannot meet (displacements far outside any workable
/// range), rather than a NaN point.
#[test]
fn fk_without_real_solution_is_none() {
    // |a_1 - b_1| = 7 > l = 2 (absolute): the spheres at mid-stroke are too far apart to meet.
    let design = Design::from_ratios("t", 4.0, 0.5, 1.0, 45.0, 0.0, 2.0, 20.0).unwrap();
    let m = Puu3::new(&design);
    assert!(m.home.is_none());
    assert_eq!(forward_kinematics(&m, [0.0; 3]), ForwardSolutions::None);
}

/// 1/κ of a perfectly orthonormal row set (any rotation) is exactly 1.
#[test]
fn inverse_condition_of_orthonormal_rows_is_one() {
    let r = nalgebra::Rotation3::from_euler_angles(0.3, -1.1, 2.0);
    let m = r.matrix();
    let rows = [
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    ];
    assert_relative_eq!(inverse_condition(&rows), 1.0, epsilon = 1e-12);
    let id = [Vec3::x(), Vec3::y(), Vec3::z()];
    assert_eq!(inverse_condition(&id), 1.0);
}

/// 1/κ is scale free: multiplying every row by the same factor leaves it unchanged.
#[test]
fn inverse_condition_is_scale_invariant() {
    let rows = [
        Vec3::new(0.9, 0.2, -0.4),
        Vec3::new(-0.1, 1.3, 0.5),
        Vec3::new(0.3, -0.7, 2.1),
    ];
    let base = inverse_condition(&rows);
    assert_relative_eq!(
        base,
        svd_inverse_condition(&rows_matrix(&rows)),
        max_relative = 1e-12
    );
    for s in [1e-8, 1e-3, 0.37, 7.5, 1e4, 1e8] {
        let scaled = rows.map(|r| r * s);
        assert_relative_eq!(inverse_condition(&scaled), base, max_relative = 1e-12);
    }
}

/// Near-singular and singular row sets: 1/κ is close to the SVD value (absolute 1e-9), in [0, 1],
/// never NaN — coplanar rows perturbed by 1e-6 and 1e-9, a zero row, two equal rows, rows of very
/// different lengths, all-zero rows.
#[test]
fn inverse_condition_near_singular_rows() {
    let u = Vec3::new(0.8, -0.3, 0.5);
    let v = Vec3::new(-0.2, 0.9, 0.4);
    let w = u.cross(&v).normalize();
    let mut cases: Vec<(&str, [Vec3; 3])> = Vec::new();
    for eps in [1e-3, 1e-6, 1e-9, 1e-12] {
        cases.push(("coplanar + eps", [u, v, 0.6 * u - 1.7 * v + eps * w]));
        cases.push(("near-equal rows", [u, v, v + eps * w]));
    }
    cases.push(("exactly coplanar", [u, v, 0.6 * u - 1.7 * v]));
    cases.push(("zero row", [u, v, Vec3::zeros()]));
    cases.push(("two equal rows", [u, v, u]));
    cases.push(("collinear rows", [u, 2.0 * u, -0.5 * u]));
    cases.push((
        "different lengths",
        [1e3 * Vec3::x(), Vec3::y(), 1e-3 * Vec3::z()],
    ));
    cases.push(("tiny rows", [1e-40 * u, 1e-40 * v, 1e-40 * w]));
    for (name, rows) in cases {
        let got = inverse_condition(&rows);
        let expected = svd_inverse_condition(&rows_matrix(&rows));
        let expected = if expected.is_nan() { 0.0 } else { expected };
        assert!(!got.is_nan(), "{name}: 1/κ is NaN for {rows:?}");
        assert!((0.0..=1.0).contains(&got), "{name}: 1/κ = {got}");
        assert!(
            (got - expected).abs() <= 1e-9,
            "{name}: 1/κ = {got:e}, SVD gives {expected:e}"
        );
    }
    assert_eq!(inverse_condition(&[Vec3::zeros(); 3]), 0.0);
    assert_relative_eq!(
        inverse_condition(&[1e3 * Vec3::x(), Vec3::y(), 1e-3 * Vec3::z()]),
        1e-6,
        max_relative = 1e-9
    );
}

/// Any design the validation accepts: α and θ over their whole ranges, b from 0 to above a.
fn any_accepted_design() -> impl Strategy<Value = Design> {
    (
        0.5f64..4.0,
        0.0f64..5.0,
        0.5f64..5.0,
        -180.0f64..180.0,
        -180.0f64..180.0,
        0.5f64..5.0,
        5.0f64..60.0,
    )
        .prop_map(|(a, b, l, alpha, theta, stroke, cone)| {
            Design::from_ratios("any", a, b, l, alpha, theta, stroke, cone).unwrap()
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, max_global_rejects: 100_000, ..ProptestConfig::default() })]

    /// docs/model.md §2's root: for every accepted design that can be assembled, the IK at the home
    /// pose gives d = 0 on every limb (the home pose lies on each limb's branch), the home pose is
    /// feasible, and points near it round-trip through FK(IK(p)) = p.
    #[test]
    fn home_pose_lies_on_the_ik_branch_over_the_accepted_range(
        design in any_accepted_design(),
        offset in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
    ) {
        let m = Puu3::new(&design);
        prop_assume!(m.home.is_some());
        let home = m.home.unwrap();
        // Skip designs whose links lie (nearly) in the base plane at home: FK degenerates there.
        prop_assume!(home.z < -1e-3 * design.value("l"));
        let tol = 1e-9 * scale(&design);
        let at_home = ik_all(&m, &home).expect("the home pose is reachable");
        for q in &at_home {
            prop_assert!(q.d.abs() <= tol, "IK at home gives d = {} for {design}", q.d);
        }
        prop_assert!(evaluate_point(&m, &home).is_ok(), "home pose infeasible for {design}");
        // A point near home: FK of its IK has it among the solutions.
        let p = home + 1e-3 * design.value("l") * Vec3::new(offset.0, offset.1, offset.2);
        let poses = ik_all(&m, &p);
        prop_assume!(poses.is_some());
        let d = poses.unwrap().map(|q| q.d);
        if let ForwardSolutions::Points(sols) = forward_kinematics(&m, d) {
            let nearest = sols.iter().map(|s| (s - p).norm()).fold(f64::INFINITY, f64::min);
            prop_assert!(nearest <= 1e-6 * scale(&design), "{design}: p {p:?} not in FK {sols:?}");
        } else {
            prop_assert!(false, "{design}: FK of IK near home has no isolated solution");
        }
    }
}

/// Designs off the negative root (b > a; α beyond 90° or below 0°) have a workspace now: the
/// cases that reported V = 0 with `assembled: true` before docs/model.md §2 named the branch.
#[test]
fn designs_off_the_negative_root_have_a_workspace() {
    use dexmap::backend::Backend;
    use dexmap::regions::RegionSpec;
    for (a, b, l, alpha) in [
        (2.0, 3.0, 4.0, 60.0),
        (3.0, 2.0, 4.0, -20.0),
        (3.0, 2.0, 4.0, 170.0),
        (1.0, 4.0, 5.0, 45.0),
    ] {
        let d = Design::from_ratios("off", a, b, l, alpha, 0.0, 2.0, 20.0).unwrap();
        let m = &dexmap::evaluate::evaluate(
            &Backend::Cpu,
            std::slice::from_ref(&d),
            96,
            &[0.5],
            &RegionSpec::default(),
        )
        .unwrap()[0];
        assert!(m.assembled && m.volume > 0.0, "{d}: V = {}", m.volume);
    }
}
