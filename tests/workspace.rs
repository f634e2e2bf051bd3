//! Integration tests of the voxel workspace on the CPU reference (docs/model.md §5–§6): symmetries,
//! invariance in a − b, grid convergence, empty workspaces, and the provable box.

use dexmap::backend::Backend;
use dexmap::cpu;
use dexmap::design::{preset, Design};
use dexmap::evaluate::{design_grid, evaluate};
use dexmap::kinematics::{
    constraint_margins, evaluate_point, forward_kinematics, inverse_kinematics_all, Puu3, Vec3,
};
use dexmap::mechanism::puu3::bounds::workspace_box;
use dexmap::mechanism::Mechanism;
use dexmap::metrics::Metrics;
use dexmap::regions::RegionSpec;
use dexmap::workspace::VoxelGrid;

mod common;
use common::Rng;

/// Margins closer to their limit than this are boundary rounding: a point there may flip.
const TINY: f64 = 1e-9;

/// A design of the paper's sweep (§7): ratios on the 0.5 grid with b < a, l/Δd in 1..4, α in
/// 0..105 by 15°, θ = 0, η = 20°, Δd = 2.
fn sweep_design(rng: &mut Rng) -> Design {
    let a = rng.step(1.0, 4.0, 0.5);
    let b = rng.step(0.5, a - 0.5, 0.5);
    let l = rng.step(1.0, 4.0, 0.5);
    let alpha = rng.step(0.0, 105.0, 15.0);
    Design::from_ratios("sweep", a, b, l, alpha, 0.0, 2.0, 20.0).unwrap()
}

/// A design anywhere in the §7 box (continuous values), θ = 0, with b < a and a random stroke.
fn continuous_design(rng: &mut Rng) -> Design {
    let a = rng.range(0.6, 4.0);
    let b = rng.range(0.5, a - 0.05);
    let l = rng.range(1.0, 4.0);
    let alpha = rng.range(0.0, 105.0);
    let stroke = rng.range(0.5, 5.0);
    Design::from_ratios("cont", a, b, l, alpha, 0.0, stroke, 20.0).unwrap()
}

/// Whether some constraint that decides feasibility at p is within rounding of its limit. For a
/// limb that cannot reach p only its reach margin counts (the others are reported as 0).
fn on_boundary(m: &Puu3, p: &Vec3) -> bool {
    constraint_margins(m, p).iter().any(|limb| {
        if limb[0] < 0.0 {
            limb[0].abs() < TINY
        } else {
            limb.iter().any(|g| g.abs() < TINY)
        }
    })
}

fn feasible(m: &Puu3, p: &Vec3) -> bool {
    evaluate_point(m, p).is_ok()
}

fn rotate(p: &Vec3, deg: f64) -> Vec3 {
    let (s, c) = deg.to_radians().sin_cos();
    Vec3::new(c * p.x - s * p.y, s * p.x + c * p.y, p.z)
}

fn mirror_y(p: &Vec3) -> Vec3 {
    Vec3::new(p.x, -p.y, p.z)
}

/// Every voxel centre of a grid.
fn centres(g: &VoxelGrid) -> Vec<Vec3> {
    let [nx, ny, nz] = g.dims;
    let mut v = Vec::with_capacity(g.total() as usize);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                v.push(g.centre(i, j, k));
            }
        }
    }
    v
}

/// Compares the feasibility of every point with that of its image under `map`, with the design
/// `m_image` at the image. Returns (feasible points, feasible images, mismatches that are not
/// boundary rounding); prints the first few of the latter.
fn compare_under(
    m: &Puu3,
    m_image: &Puu3,
    points: &[Vec3],
    map: impl Fn(&Vec3) -> Vec3,
) -> (usize, usize, usize) {
    let (mut count, mut count_image, mut bad) = (0, 0, 0);
    for p in points {
        let q = map(p);
        let (fp, fq) = (feasible(m, p), feasible(m_image, &q));
        count += usize::from(fp);
        count_image += usize::from(fq);
        if fp != fq && !on_boundary(m, p) && !on_boundary(m_image, &q) {
            if bad < 5 {
                eprintln!(
                    "mismatch: p = {p:?} {:?}, image {q:?} {:?}",
                    evaluate_point(m, p),
                    evaluate_point(m_image, &q)
                );
            }
            bad += 1;
        }
    }
    (count, count_image, bad)
}

/// Some θ = 0 designs: the two paper designs, the linear delta, and random sweep designs that
/// have a non-empty workspace.
fn symmetric_designs() -> Vec<Design> {
    let mut v = vec![
        preset("paper-max-volume").unwrap(),
        preset("paper-max-sur").unwrap(),
        preset("linear-delta").unwrap(),
    ];
    let mut rng = Rng(7);
    while v.len() < 6 {
        let d = sweep_design(&mut rng);
        let m = Puu3::new(&d);
        if let Some(g) = design_grid(&Mechanism::Puu3(m.clone()), 32) {
            if cpu::reduce(&Mechanism::Puu3(m.clone()), &g, 0.0).0.feasible > 50 {
                v.push(d);
            }
        }
    }
    v
}

/// With θ = 0 the workspace is invariant under rotation by ±120° about z and under the mirror
/// y → −y: at every voxel centre of the design's grid (res 48), p and its images are both
/// feasible or both infeasible, except within rounding of a constraint boundary; the feasible
/// counts of the point set and of its images agree up to those boundary cases.
#[test]
fn theta_zero_workspace_has_rotation_and_mirror_symmetry() {
    for design in symmetric_designs() {
        let m = Puu3::new(&design);
        let grid = design_grid(&Mechanism::Puu3(m.clone()), 48).expect("non-empty design");
        let points = centres(&grid);
        for (what, map) in [
            (
                "rotation +120°",
                Box::new(|p: &Vec3| rotate(p, 120.0)) as Box<dyn Fn(&Vec3) -> Vec3>,
            ),
            ("rotation -120°", Box::new(|p: &Vec3| rotate(p, -120.0))),
            ("mirror y -> -y", Box::new(mirror_y)),
        ] {
            let (n, n_image, bad) = compare_under(&m, &m, &points, map);
            assert!(n > 100, "{}: only {n} feasible voxels", design.name);
            assert_eq!(bad, 0, "{}: {what}: {bad} mismatches", design.name);
            let boundary = points.iter().filter(|p| on_boundary(&m, p)).count();
            assert!(
                n.abs_diff(n_image) <= 2 * boundary + bad,
                "{}: {what}: {n} feasible points, {n_image} feasible images",
                design.name
            );
        }
    }
}

/// The checker above has teeth: with θ = 25° the 120° symmetry still holds (the mechanism is
/// 3-fold symmetric for any θ) but the mirror y → −y does not; the mirror image of the θ
/// workspace is the workspace of the design with −θ.
#[test]
fn twisted_workspace_mirrors_to_negative_theta() {
    let d = Design::from_ratios("tw", 2.0, 1.0, 3.0, 60.0, 25.0, 2.0, 20.0).unwrap();
    let mut d_neg = d.clone();
    d_neg.set("theta", -25.0);
    let (m, m_neg) = (Puu3::new(&d), Puu3::new(&d_neg));
    let points = centres(&design_grid(&Mechanism::Puu3(m.clone()), 48).unwrap());
    let (n, _, bad) = compare_under(&m, &m, &points, |p| rotate(p, 120.0));
    assert!(n > 100);
    assert_eq!(bad, 0, "θ = 25°: 120° rotation symmetry broken");
    let (_, _, bad) = compare_under(&m, &m, &points, mirror_y);
    assert!(
        bad > 100,
        "θ = 25° workspace is mirror symmetric? ({bad} mismatches)"
    );
    let (_, _, bad) = compare_under(&m, &m_neg, &points, mirror_y);
    assert_eq!(bad, 0, "mirror of θ = 25° is not the θ = −25° workspace");
}

/// With θ = 0 the kinematics depend on a and b only through a − b: designs with the same a − b,
/// l, α, Δd and η give the same IK displacements, feasibility and 1/κ at every point (to 1e-12),
/// and the same V, GDI and max|p_z| from `evaluate`; SUR scales as 1/a² through V* only.
#[test]
fn theta_zero_depends_on_a_minus_b_only() {
    let mut rng = Rng(11);
    let mut pairs = vec![(
        preset("paper-max-volume").unwrap(),
        Design::from_ratios("shifted", 2.25, 1.25, 4.0, 75.0, 0.0, 2.0, 20.0).unwrap(),
    )];
    while pairs.len() < 4 {
        let d = continuous_design(&mut rng);
        let shift = rng.range(-0.4, 1.5).max(-d.b_ratio());
        let e = Design::from_ratios(
            "shifted",
            d.a_ratio() + shift,
            d.b_ratio() + shift,
            d.l_ratio(),
            d.value("alpha"),
            0.0,
            d.value("stroke"),
            20.0,
        )
        .unwrap();
        let m = Puu3::new(&d);
        if design_grid(&Mechanism::Puu3(m.clone()), 32)
            .is_some_and(|g| cpu::reduce(&Mechanism::Puu3(m.clone()), &g, 0.0).0.feasible > 50)
        {
            pairs.push((d, e));
        }
    }
    for (d1, d2) in &pairs {
        let (m1, m2) = (Puu3::new(d1), Puu3::new(d2));
        let tol = 1e-12 * d1.value("l").max(d1.value("a").max(d2.value("a"))) * 10.0;
        let grid = design_grid(&Mechanism::Puu3(m1.clone()), 40).unwrap();
        let mut feasible_count = 0;
        for p in centres(&grid) {
            let (q1, q2) = (
                inverse_kinematics_all(&m1, &p),
                inverse_kinematics_all(&m2, &p),
            );
            for (a, b) in q1.iter().zip(&q2) {
                match (a, b) {
                    (Some(a), Some(b)) => {
                        assert!((a.d - b.d).abs() <= tol, "{d1} vs {d2}: d differs at {p:?}");
                        assert!((a.link_dir - b.link_dir).norm() <= 1e-12);
                    }
                    (None, None) => {}
                    _ => assert!(on_boundary(&m1, &p), "reach differs at {p:?}"),
                }
            }
            match (evaluate_point(&m1, &p), evaluate_point(&m2, &p)) {
                (Ok(k1), Ok(k2)) => {
                    feasible_count += 1;
                    assert!((k1 - k2).abs() <= 1e-12, "1/κ {k1} vs {k2} at {p:?}");
                }
                (Err(r1), Err(r2)) => assert_eq!(r1, r2, "fail reasons differ at {p:?}"),
                (r1, r2) => assert!(
                    on_boundary(&m1, &p) || on_boundary(&m2, &p),
                    "feasibility differs at {p:?}: {r1:?} vs {r2:?}"
                ),
            }
        }
        assert!(feasible_count > 50);

        let ms = evaluate(
            &Backend::Cpu,
            &[d1.clone(), d2.clone()],
            40,
            &[0.0, 0.5, 1.0],
            &RegionSpec::default(),
        )
        .unwrap();
        let (v1, v2) = (&ms[0], &ms[1]);
        assert!(v1.volume > 0.0);
        assert!(
            (v1.volume - v2.volume).abs() <= 1e-9 * v1.volume,
            "V {} vs {}",
            v1.volume,
            v2.volume
        );
        assert!(
            (v1.gdi - v2.gdi).abs() <= 1e-9,
            "GDI {} vs {}",
            v1.gdi,
            v2.gdi
        );
        assert!((v1.max_abs_z - v2.max_abs_z).abs() <= 1e-9 * v1.max_abs_z);
        // a enters only V* = (3√3/4) a² max|p_z|.
        let (s1, s2) = (
            v1.sur * d1.value("a") * d1.value("a"),
            v2.sur * d2.value("a") * d2.value("a"),
        );
        assert!((s1 - s2).abs() <= 1e-9 * s1, "SUR·a² {s1} vs {s2}");
    }
}

/// The voxel volume converges: V of the paper's max-volume and max-SUR designs at res 48 and at
/// res 96 agree within 1 %.
#[test]
fn volume_converges_with_resolution() {
    for name in ["paper-max-volume", "paper-max-sur"] {
        let d = preset(name).unwrap();
        let coarse = &evaluate(
            &Backend::Cpu,
            std::slice::from_ref(&d),
            48,
            &[0.0, 0.5, 1.0],
            &RegionSpec::default(),
        )
        .unwrap()[0];
        let fine = &evaluate(
            &Backend::Cpu,
            std::slice::from_ref(&d),
            96,
            &[0.0, 0.5, 1.0],
            &RegionSpec::default(),
        )
        .unwrap()[0];
        assert!(coarse.volume > 0.0 && fine.volume > 0.0);
        let rel = (coarse.volume - fine.volume).abs() / fine.volume;
        assert!(
            rel < 0.01,
            "{name}: V = {} at res 48, {} at res 96 ({:.3} %)",
            coarse.volume,
            fine.volume,
            100.0 * rel
        );
        assert!(
            (coarse.gdi - fine.gdi).abs() < 0.01,
            "{name}: GDI {} vs {}",
            coarse.gdi,
            fine.gdi
        );
    }
}

fn assert_all_finite(m: &Metrics) {
    let mut values = vec![
        m.volume,
        m.volume_per_stroke3,
        m.gdi,
        m.robot_size,
        m.max_abs_z,
        m.sur,
        m.voxel_size,
        m.seconds,
        m.voxels_per_second,
    ];
    values.extend(m.bbox_min);
    values.extend(m.bbox_max);
    values.extend(m.mixed.values());
    assert!(
        values.iter().all(|v| v.is_finite()),
        "non-finite value in {m:?}"
    );
}

/// A design whose home pose cannot be assembled (|a_1 − b_1| > l) has an empty workspace, reported
/// as Ok metrics with V = 0 and assembled = false, not as an error or NaN; its JSON writes GDI and
/// SUR, which do not exist for it, as `null` (the fields hold 0, which the rankings use).
#[test]
fn unassemblable_design_has_empty_workspace() {
    let d = Design::from_ratios("empty", 4.0, 0.5, 1.0, 45.0, 0.0, 2.0, 20.0).unwrap();
    let mech = Puu3::new(&d);
    assert!(mech.home.is_none());
    assert!(workspace_box(&mech).is_none());
    let m = &evaluate(
        &Backend::Cpu,
        &[d],
        32,
        &[0.0, 0.5, 1.0],
        &RegionSpec::default(),
    )
    .unwrap()[0];
    assert!(!m.assembled);
    assert_eq!((m.volume, m.gdi, m.sur), (0.0, 0.0, 0.0));
    assert_eq!(m.feasible_voxels, 0);
    assert!(m.mixed.values().all(|&v| v == 0.0), "{:?}", m.mixed);
    assert_all_finite(m);
    let json = serde_json::to_value(m).unwrap();
    assert!(json["gdi"].is_null() && json["sur"].is_null(), "{json}");
    assert_eq!(json["volume"], 0.0);
    assert!(!json.to_string().contains("NaN"), "{json}");
}

/// The grid's outermost layer of voxels lies outside the provable box, so it is empty: no box
/// growth and no feasible boundary voxel, for random designs across the §7 ranges at res 32.
#[test]
fn outer_voxel_layer_is_empty() {
    let mut rng = Rng(2024);
    let mut designs: Vec<Design> = (0..12).map(|_| sweep_design(&mut rng)).collect();
    designs.extend((0..8).map(|_| continuous_design(&mut rng)));
    let metrics = evaluate(
        &Backend::Cpu,
        &designs,
        32,
        &[0.0, 0.5, 1.0],
        &RegionSpec::default(),
    )
    .unwrap();
    let mut non_empty = 0;
    for (d, met) in designs.iter().zip(&metrics) {
        let m = Puu3::new(d);
        // A thin workspace's grid is fitted to it (tested in thin_workspace_gets_a_fitted_grid);
        // the provable box's grid is what this test is about.
        if met.fitted_grid {
            non_empty += 1;
            assert_all_finite(met);
            continue;
        }
        assert_eq!(met.box_growths, 0, "{d}: grid had to grow");
        if let Some(grid) = design_grid(&Mechanism::Puu3(m.clone()), 32) {
            let s = cpu::reduce(&Mechanism::Puu3(m.clone()), &grid, 0.0).0;
            assert_eq!(
                s.boundary_feasible, 0,
                "{d}: feasible voxels on the outer layer"
            );
            assert_eq!(s.feasible, met.feasible_voxels, "{d}");
            non_empty += usize::from(s.feasible > 0);
        }
        assert_all_finite(met);
    }
    assert!(
        non_empty >= 10,
        "only {non_empty} of 20 designs have a workspace"
    );
}

/// The box is provable: every feasible working FK solution over the stroke cube lies inside
/// `workspace_box`.
#[test]
fn feasible_fk_points_lie_in_the_box() {
    let mut rng = Rng(99);
    let mut checked = 0;
    for _ in 0..30 {
        let d = continuous_design(&mut rng);
        let m = Puu3::new(&d);
        let Some(b) = workspace_box(&m) else { continue };
        for _ in 0..2000 {
            let q = [0, 1, 2].map(|_| rng.range(-m.half_stroke, m.half_stroke));
            let Some(p) = forward_kinematics(&m, q).working() else {
                continue;
            };
            if !feasible(&m, &p) {
                continue;
            }
            checked += 1;
            for k in 0..3 {
                let slack = 1e-9 * d.value("l");
                assert!(
                    p[k] >= b.min[k] - slack && p[k] <= b.max[k] + slack,
                    "{d}: feasible FK point {p:?} outside box {b:?}"
                );
            }
        }
    }
    assert!(checked > 1000, "only {checked} feasible FK points");
}

/// `cpu::reduce` agrees with `evaluate_point` run over the grid's voxel centres: same feasible
/// count (up to boundary rounding), Σ 1/κ, max|p_z|, and the fail counts add up to the rest.
#[test]
fn reduce_matches_pointwise_evaluation() {
    let d = preset("paper-max-sur").unwrap();
    let m = Puu3::new(&d);
    let grid = design_grid(&Mechanism::Puu3(m.clone()), 48).unwrap();
    let s = cpu::reduce(&Mechanism::Puu3(m.clone()), &grid, 0.0).0;
    let (mut n, mut sum, mut zmax, mut boundary) = (0u64, 0.0, 0.0f64, 0u64);
    for p in centres(&grid) {
        if let Ok(k) = evaluate_point(&m, &p) {
            n += 1;
            sum += k;
            zmax = zmax.max(p.z.abs());
        }
        boundary += u64::from(on_boundary(&m, &p));
    }
    assert!(n > 1000);
    assert!(
        s.feasible.abs_diff(n) <= boundary,
        "reduce {} vs pointwise {n}",
        s.feasible
    );
    if s.feasible == n {
        assert!(
            (s.sum_inv_cond - sum).abs() <= 1e-9 * sum,
            "Σ 1/κ {} vs {sum}",
            s.sum_inv_cond
        );
        assert_eq!(s.max_abs_z, zmax);
    }
    assert_eq!(s.feasible + s.fail_counts.iter().sum::<u64>(), grid.total());
    assert_eq!(
        s,
        cpu::reduce(&Mechanism::Puu3(m.clone()), &grid, 0.0).0,
        "reduce is not deterministic"
    );

    let met = &evaluate(
        &Backend::Cpu,
        std::slice::from_ref(&d),
        48,
        &[0.0, 0.5, 1.0],
        &RegionSpec::default(),
    )
    .unwrap()[0];
    assert_eq!(met.feasible_voxels, s.feasible);
    assert!((met.volume - s.feasible as f64 * grid.voxel_size.powi(3)).abs() <= 1e-12 * met.volume);
    let v_star = 3.0 * 3f64.sqrt() / 4.0 * d.value("a") * d.value("a") * met.max_abs_z;
    assert!((met.sur - met.volume / v_star).abs() <= 1e-12);
    assert!((met.gdi - s.sum_inv_cond / s.feasible as f64).abs() <= 1e-12);
    assert!(met.gdi > 0.0 && met.gdi <= 1.0 && met.sur > 0.0);
    assert!((met.mixed["0.5"] - 0.5 * (met.gdi + met.sur)).abs() <= 1e-12);
}

/// The outer-layer check can fire: on a grid laid over a box half the size of the provable one,
/// `cpu::reduce` counts feasible voxels on the outer layer, exactly those `evaluate_point` finds
/// feasible there; growing the grid by enough layers empties the outer layer again.
#[test]
fn too_small_grid_has_feasible_boundary_voxels() {
    let d = preset("paper-max-volume").unwrap();
    let m = Puu3::new(&d);
    let b = workspace_box(&m).unwrap();
    let half = dexmap::workspace::Aabb {
        min: std::array::from_fn(|k| 0.75 * b.min[k] + 0.25 * b.max[k]),
        max: std::array::from_fn(|k| 0.25 * b.min[k] + 0.75 * b.max[k]),
    };
    let grid = VoxelGrid::covering(&half, 32);
    let s = cpu::reduce(&Mechanism::Puu3(m.clone()), &grid, 0.0).0;
    let [nx, ny, nz] = grid.dims;
    let mut expected = 0;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                if grid.on_boundary(i, j, k) && feasible(&m, &grid.centre(i, j, k)) {
                    expected += 1;
                }
            }
        }
    }
    assert!(expected > 0, "half-size box should cut the workspace");
    assert_eq!(s.boundary_feasible, expected);
    let grown = grid.grown(nx.max(ny).max(nz));
    assert_eq!(
        cpu::reduce(&Mechanism::Puu3(m.clone()), &grown, 0.0)
            .0
            .boundary_feasible,
        0
    );
    assert!(
        cpu::reduce(&Mechanism::Puu3(m.clone()), &grown, 0.0)
            .0
            .feasible
            > s.feasible
    );
}

/// Regression (issue: thin workspaces): a design whose workspace is far smaller than its provable
/// box reported V = 0 at res 64 (res 512 gives about 1.62). The grid is now fitted to the
/// workspace a coarse probe finds, so res 64 sees it, close to the fine value.
#[test]
fn thin_workspace_gets_a_fitted_grid() {
    let d = Design::from_ratios("thin", 100.0, 50.0, 100.0, 45.0, 0.0, 1.0, 20.0).unwrap();
    let m = &evaluate(
        &Backend::Cpu,
        std::slice::from_ref(&d),
        64,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap()[0];
    assert!(m.fitted_grid, "the grid was not fitted");
    assert!(m.feasible_voxels > 1000, "{} voxels", m.feasible_voxels);
    assert!((m.volume - 1.62).abs() < 0.05 * 1.62, "V = {}", m.volume);
    // A workspace filling its box is left alone.
    let p = &evaluate(
        &Backend::Cpu,
        &[preset("paper-max-volume").unwrap()],
        64,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap()[0];
    assert!(!p.fitted_grid);
}

/// Regression (issue: silently wrong at huge scale): `eval --a 3 --b 2 --l 4 --alpha 75 --stroke
/// 1e6 --res 32` gave V = 0 ± 0, not under-resolved, while the home pose is feasible; at stroke
/// 1e5, V = 0 at res 32 and 96 but 30.24 at res 64. The workspace (V ≈ 30.3 at any such stroke)
/// is a compact blob in a provable box a thousand times its size: a coarse probe's lone hit gave a
/// grid still far too coarse to see it. The grid is now fitted again inside until it shows.
#[test]
fn huge_stroke_never_reports_an_empty_workspace() {
    for stroke in [1e3, 1e5, 1e6] {
        let d = Design::from_ratios(
            "huge stroke",
            3.0 / stroke,
            2.0 / stroke,
            4.0 / stroke,
            75.0,
            0.0,
            stroke,
            20.0,
        )
        .unwrap();
        for res in [32, 64, 96] {
            let m = &evaluate(
                &Backend::Cpu,
                std::slice::from_ref(&d),
                res,
                &[0.5],
                &RegionSpec::default(),
            )
            .unwrap()[0];
            assert!(m.feasible_voxels > 0, "stroke {stroke} res {res}: no voxel");
            // Within its error bar (doubled: the bar is an estimate) of the fine value, 30.3.
            assert!(
                (m.volume - 30.3).abs() <= 2.0 * m.errors.volume + 0.02 * 30.3,
                "stroke {stroke} res {res}: V = {} ± {}",
                m.volume,
                m.errors.volume
            );
        }
    }
}

/// Regression (same issue): a long link (l = 10⁴ Δd) gave V = 0 unflagged. Its workspace is a
/// sheet far thinner than it is wide, which no cubic grid of these resolutions resolves: it now
/// gets a volume and is flagged under-resolved, never "empty".
#[test]
fn long_link_is_under_resolved_not_empty() {
    let d = Design::from_ratios("long link", 1.5, 1.0, 1e4, 75.0, 0.0, 2.0, 20.0).unwrap();
    for res in [32, 64] {
        let m = &evaluate(
            &Backend::Cpu,
            std::slice::from_ref(&d),
            res,
            &[0.5],
            &RegionSpec::default(),
        )
        .unwrap()[0];
        assert!(m.home_feasible);
        assert!(
            m.volume > 0.0 && m.errors.volume > 0.0,
            "res {res}: V = {}",
            m.volume
        );
        assert!(m.under_resolved, "res {res}: not flagged");
    }
}

/// A design whose home pose is feasible but whose grid shows no feasible voxel is flagged
/// under-resolved (its workspace is thinner than a voxel), whatever its other figures.
#[test]
fn feasible_home_with_no_voxel_is_under_resolved() {
    let d = preset("paper-max-volume").unwrap();
    let mut m = evaluate(
        &Backend::Cpu,
        std::slice::from_ref(&d),
        32,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap()
    .remove(0);
    assert!(m.home_feasible && !m.under_resolved);
    m.feasible_voxels = 0;
    m.judge(&dexmap::metrics::Trust::default());
    assert!(m.under_resolved);
}
