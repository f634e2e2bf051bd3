//! The hierarchical evaluator (`dexmap::hierarchy`) against the dense one (`dexmap::cpu`): the
//! same classification of every fine voxel (V, the fail counts by reason, the outer layer's
//! feasible voxels, the box of feasible cells, max|p_z| bit for bit) on random designs of both
//! mechanisms at several resolutions, odd ones too, by halves and whole; GDI equal to rounding
//! with the exact inside sum and within the stated error with quadrature; and the cell tests
//! themselves against brute force on balls cut by constraint surfaces.

use dexmap::cpu::reduce_with_symmetry;
use dexmap::design::{preset, preset_names, Design};
use dexmap::evaluate::design_grid;
use dexmap::hierarchy::{
    reduce_hierarchical_regions, reduce_hierarchical_with, HierarchicalSums, HierarchyOptions,
    InsideSum,
};
use dexmap::kernel::{Failure, VoxelKernel};
use dexmap::kinematics::Vec3;
use dexmap::mechanism::Mechanism;
use dexmap::regions::{find_regions, RegionSpec, Regions, Requirement, Shape};
use dexmap::sums::Sums;
use dexmap::workspace::VoxelGrid;

mod common;
use common::{draw, Rng};

/// Asserts that the hierarchical sums classify every voxel as the dense ones do, and that
/// Σ1/κ agrees within `inv_cond_slack` (relative) plus the stated error.
fn assert_same_classification(
    what: &str,
    dense: &Sums,
    hier: &HierarchicalSums,
    inv_cond_slack: f64,
) {
    let s = &hier.sums;
    assert_eq!(s.feasible, dense.feasible, "{what}: feasible");
    assert_eq!(s.fail_counts, dense.fail_counts, "{what}: fail counts");
    assert_eq!(
        s.boundary_feasible, dense.boundary_feasible,
        "{what}: boundary"
    );
    assert_eq!(s.feasible_cells, dense.feasible_cells, "{what}: cells");
    assert_eq!(
        s.max_abs_z.to_bits(),
        dense.max_abs_z.to_bits(),
        "{what}: max|z|"
    );
    assert_eq!(hier.contradictions, 0, "{what}: contradictions");
    // The error estimates' sums: the dense loop's second pass over the same classification.
    assert_eq!(
        s.refined_voxels, dense.refined_voxels,
        "{what}: refined voxels"
    );
    assert_eq!(
        s.fraction_excess.to_bits(),
        dense.fraction_excess.to_bits(),
        "{what}: fraction excess"
    );
    assert_eq!(
        s.fraction_excess_inv_cond.to_bits(),
        dense.fraction_excess_inv_cond.to_bits(),
        "{what}: fraction excess × 1/κ"
    );
    let diff = (s.sum_inv_cond - dense.sum_inv_cond).abs();
    let allowed = inv_cond_slack * dense.sum_inv_cond.abs() + hier.sums.inv_cond_error;
    assert!(
        diff <= allowed,
        "{what}: Σ1/κ {} vs dense {} (diff {diff:e}, allowed {allowed:e})",
        s.sum_inv_cond,
        dense.sum_inv_cond
    );
}

/// Asserts that the hierarchical regions are the dense ones: the same places, sizes, voxels,
/// margins and minimum 1/κ bit for bit, the mean 1/κ to rounding.
fn assert_same_regions(what: &str, dense: &Regions, hier: &Regions) {
    let mut pairs = vec![
        ("cylinder", &dense.cylinder, &hier.cylinder),
        ("box", &dense.cuboid, &hier.cuboid),
    ];
    if let (Some(d), Some(h)) = (&dense.required, &hier.required) {
        assert_eq!(
            h.margins, d.margins,
            "{what}: the required region's margins"
        );
        assert_eq!(h.answer, d.answer, "{what}: the required region's answer");
        pairs.push(("required region", &d.placed, &h.placed));
    }
    assert_eq!(dense.required.is_some(), hier.required.is_some(), "{what}");
    for (shape, d, h) in pairs {
        assert_eq!(
            (
                h.width,
                h.height,
                h.z_lo,
                h.voxels,
                h.min_inv_cond.to_bits()
            ),
            (
                d.width,
                d.height,
                d.z_lo,
                d.voxels,
                d.min_inv_cond.to_bits()
            ),
            "{what}: the {shape}"
        );
        assert!(
            (h.mean_inv_cond - d.mean_inv_cond).abs() <= 1e-12,
            "{what}: the {shape}'s mean 1/κ {} vs dense {}",
            h.mean_inv_cond,
            d.mean_inv_cond
        );
    }
}

/// Every way of evaluating `design` at `res` against the dense evaluation: exact and by
/// quadrature, whole and by halves, with coarse cells of 8³ and 16³. Returns the exact
/// evaluation's totals (by halves, 16³ cells), for the callers' checks that cells settled.
fn compare_all(design: &Design, res: u32) -> Option<HierarchicalSums> {
    let m = Mechanism::new(design);
    let grid = design_grid(&m, res)?;
    let mut last = None;
    for symmetry in [false, true] {
        let dense = reduce_with_symmetry(&m, &grid, 0.5, symmetry).0;
        for coarse_log2 in [3, 4] {
            for inside in [InsideSum::Exact, InsideSum::Quadrature] {
                let options = HierarchyOptions {
                    coarse_log2,
                    inside,
                    symmetry,
                    estimates: true,
                };
                let hier = reduce_hierarchical_with(&m, &grid, &options);
                let what = format!(
                    "{} at res {res} ({:?}, {inside:?}, 2^{coarse_log2}, symmetry {symmetry})",
                    design.name, grid.dims
                );
                let slack = if inside == InsideSum::Exact {
                    1e-12
                } else {
                    1e-10
                };
                assert_same_classification(&what, &dense, &hier, slack);
                if inside == InsideSum::Exact {
                    assert_eq!(hier.sums.inv_cond_error, 0.0, "{what}");
                }
                last = Some(hier);
            }
            // With the usable regions, at the floor 0 (bad: infeasible) and 0.5, and a
            // required cylinder the largest one's size (which fits, or barely not).
            for floor in [0.0, 0.5] {
                let (dense_sums, profile) = reduce_with_symmetry(&m, &grid, floor, symmetry);
                let mut spec = RegionSpec {
                    min_inv_cond: floor,
                    ..RegionSpec::default()
                };
                let largest = find_regions(&profile, &grid, &spec).cylinder;
                spec.require = Some(Requirement {
                    shape: Shape::Cylinder,
                    width: largest.width.max(grid.voxel_size),
                    height: largest.height.max(grid.voxel_size),
                });
                let dense = find_regions(&profile, &grid, &spec);
                let options = HierarchyOptions {
                    coarse_log2,
                    inside: InsideSum::Quadrature,
                    symmetry,
                    estimates: true,
                };
                let (hier, regions) = reduce_hierarchical_regions(&m, &grid, &options, &spec);
                let what = format!(
                    "{} at res {res} ({:?}, regions at {floor}, 2^{coarse_log2}, symmetry {symmetry})",
                    design.name, grid.dims
                );
                let slack = if floor > 0.0 { 1e-12 } else { 1e-10 };
                assert_same_classification(&what, &dense_sums, &hier, slack);
                if floor > 0.0 {
                    assert_eq!(hier.sums.inv_cond_error, 0.0, "{what}: Σ1/κ is exact");
                }
                assert_same_regions(&what, &dense, &regions);
            }
        }
    }
    last
}

fn random_puu3(rng: &mut Rng) -> Design {
    common::random_section7(rng, "puu3")
}

#[test]
fn hierarchical_classification_equals_dense_on_random_3puu_designs() {
    let mut settled = 0;
    for (n, design) in draw(random_puu3, 26, 24).iter().enumerate() {
        let res = [24, 37, 48][n % 3];
        if let Some(h) = compare_all(design, res) {
            settled += h.cells_settled;
        }
    }
    assert!(settled > 1000, "the cell test settled only {settled} cells");
}

#[test]
fn hierarchical_classification_equals_dense_on_random_rotary_deltas() {
    let mut settled = 0;
    for (n, design) in draw(common::random_delta, 2626, 24).iter().enumerate() {
        let res = [24, 37, 48][n % 3];
        if let Some(h) = compare_all(design, res) {
            settled += h.cells_settled;
        }
    }
    assert!(settled > 1000, "the cell test settled only {settled} cells");
}

#[test]
fn hierarchical_classification_equals_dense_at_finer_and_odd_resolutions() {
    let mut designs = draw(random_puu3, 96, 3);
    designs.extend(draw(common::random_delta, 9696, 3));
    for (n, design) in designs.iter().enumerate() {
        compare_all(design, [96, 77, 64][n % 3]);
    }
}

#[test]
fn hierarchical_classification_equals_dense_on_every_preset() {
    for name in preset_names() {
        let design = preset(name).unwrap();
        for res in [64, 101] {
            let h = compare_all(&design, res).unwrap();
            // The point of it: most of the grid is settled in cells, not voxel by voxel.
            let grid = design_grid(&Mechanism::new(&design), res).unwrap();
            assert!(
                h.voxels_evaluated * 2 < grid.total(),
                "{name} at res {res}: {} of {} voxels evaluated one by one",
                h.voxels_evaluated,
                grid.total()
            );
        }
    }
}

/// GDI's inside sum by quadrature: within its stated error of the exact sum, the error small
/// beside the sum, and the 1/κ evaluations far fewer than the feasible voxels.
#[test]
fn quadrature_inside_sum_is_within_its_error_estimate_and_cheaper() {
    for name in ["paper-max-volume", "rotary-delta"] {
        let m = Mechanism::new(&preset(name).unwrap());
        let grid = design_grid(&m, 192).unwrap();
        let run = |inside| {
            reduce_hierarchical_with(
                &m,
                &grid,
                &HierarchyOptions {
                    inside,
                    ..HierarchyOptions::default()
                },
            )
        };
        let (exact, quad) = (run(InsideSum::Exact), run(InsideSum::Quadrature));
        assert_eq!(exact.sums.feasible, quad.sums.feasible, "{name}");
        let diff = (quad.sums.sum_inv_cond - exact.sums.sum_inv_cond).abs();
        assert!(
            diff <= quad.sums.inv_cond_error + 1e-10 * exact.sums.sum_inv_cond,
            "{name}: diff {diff:e} beyond the estimate {:e}",
            quad.sums.inv_cond_error
        );
        assert!(
            quad.sums.inv_cond_error < 1e-3 * exact.sums.sum_inv_cond,
            "{name}: error estimate {:e} of {:e}",
            quad.sums.inv_cond_error,
            exact.sums.sum_inv_cond
        );
        assert!(
            quad.voxels_evaluated + quad.quadrature_points < exact.voxels_evaluated,
            "{name}: quadrature saved nothing"
        );
    }
}

/// A random point of the ball of `radius` about `c`: a third of them on its sphere, where a
/// constraint's extremes over the ball lie.
fn point_in_ball(rng: &mut Rng, c: &Vec3, radius: f64) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        let n = v.norm();
        if !(1e-6..=1.0).contains(&n) {
            continue;
        }
        let r = if rng.one_in(3) { radius / n } else { radius };
        return c + v * r;
    }
}

/// A point where the per-point test changes its verdict, with the codes on its two sides (0
/// feasible), bisected between two points of different codes: the home pose or a random
/// feasible point of the grid's box, and a random point of it; or with `wanted`, a random point
/// of that code and a feasible one found within a few voxels of it. None when the draw found
/// no such pair.
fn surface_point(
    m: &Mechanism,
    grid: &VoxelGrid,
    rng: &mut Rng,
    wanted: Option<u8>,
) -> Option<(Vec3, u8, u8)> {
    let b = grid.bounds();
    let random = |rng: &mut Rng| {
        Vec3::new(
            rng.range(b.min[0], b.max[0]),
            rng.range(b.min[1], b.max[1]),
            rng.range(b.min[2], b.max[2]),
        )
    };
    let code = |p: &Vec3| m.evaluate_point(p).err().unwrap_or(0);
    let (inside, outside) = match wanted {
        Some(c) => {
            let outside = (0..400).map(|_| random(rng)).find(|p| code(p) == c)?;
            let h = grid.voxel_size;
            let inside = (0..400)
                .map(|_| point_in_ball(rng, &outside, 6.0 * h))
                .find(|p| code(p) == 0)?;
            (inside, outside)
        }
        None => {
            let feasible = (0..400).map(|_| random(rng)).find(|p| code(p) == 0);
            let inside = if rng.one_in(3) {
                m.home().or(feasible)
            } else {
                feasible.or(m.home())
            }?;
            (inside, random(rng))
        }
    };
    let (mut a, mut z) = (inside, outside);
    if code(&a) == code(&z) {
        return None;
    }
    for _ in 0..60 {
        let mid = 0.5 * (a + z);
        if code(&mid) == code(&a) {
            a = mid;
        } else {
            z = mid;
        }
    }
    Some((a, code(&a), code(&z)))
}

/// The cell test of `k` on balls about points near constraint surfaces, against the per-point
/// test at many points of each ball: a settled ball whose points disagree fails the test.
/// Returns how many balls were settled and how many not. With `wanted`, the surfaces are
/// those between feasible points and points of that code.
fn brute_force_cells<K: VoxelKernel>(
    k: &K,
    m: &Mechanism,
    grid: &VoxelGrid,
    rng: &mut Rng,
    balls: usize,
    wanted: Option<u8>,
) -> (u64, u64) {
    let h = grid.voxel_size;
    let near = k.near_test(h);
    let verdict = |p: &Vec3| {
        k.check::<false>(p, &near, &mut 0)
            .map(|_| ())
            .map_err(|f: Failure| f)
    };
    let (mut settled, mut open) = (0, 0);
    let (mut made, mut tries) = (0, 0);
    while made < balls && tries < 100 * balls {
        tries += 1;
        let Some((q, from, to)) = surface_point(m, grid, rng, wanted) else {
            continue;
        };
        if wanted.is_some_and(|c| (from, to) != (0, c)) {
            continue;
        }
        made += 1;
        let radius = h * rng.range(0.3, 6.0);
        // Centres on the surface and off it by up to eight radii.
        let off = 8.0 * radius * rng.next();
        let c = point_in_ball(rng, &q, off);
        let Some(expected) = k.settle_cell(&c, radius) else {
            open += 1;
            continue;
        };
        settled += 1;
        let third = k.settle_limb(&c, radius, 2);
        for _ in 0..300 {
            let p = point_in_ball(rng, &c, radius);
            assert_eq!(
                verdict(&p),
                expected,
                "settled ball at {c:?} radius {radius} disagrees at {p:?}"
            );
            if let Some(code) = third {
                assert_eq!(
                    k.limb_code(&p, 2),
                    code,
                    "limb 3 at {p:?} in {c:?} r {radius}"
                );
            }
        }
    }
    (settled, open)
}

#[test]
fn cell_test_never_settles_a_ball_whose_points_disagree() {
    let mut rng = Rng(2626);
    let mut designs = draw(random_puu3, 7, 12);
    designs.extend(draw(common::random_delta, 77, 12));
    designs.extend(preset_names().iter().map(|n| preset(n).unwrap()));
    let (mut settled, mut open) = (0, 0);
    for design in &designs {
        let m = Mechanism::new(design);
        let Some(grid) = design_grid(&m, 64) else {
            continue;
        };
        let (s, o) = match &m {
            Mechanism::Puu3(k) => brute_force_cells(k, &m, &grid, &mut rng, 60, None),
            Mechanism::RotaryDelta(k) => brute_force_cells(k, &m, &grid, &mut rng, 60, None),
        };
        settled += s;
        open += o;
    }
    // Balls near the surfaces: many settled (on one side), many not (cut by a surface).
    assert!(
        settled > 200 && open > 200,
        "settled {settled}, open {open}"
    );
}

/// The feasible points' 1/κ without the tests (the regions' pass): one value per point, bit for
/// bit those of `check`, `scaled_rows` and `inverse_condition`, for runs of every length mod 4
/// (the lanes' tail).
fn assert_feasible_inverse_conditions_exact<K: VoxelKernel>(k: &K, grid: &VoxelGrid) -> usize {
    let near = k.near_test(grid.voxel_size);
    let mut points = Vec::new();
    for kk in 0..grid.dims[2] {
        for j in 0..grid.dims[1] {
            for i in 0..grid.dims[0] {
                let p = grid.centre(i, j, kk);
                if k.check::<false>(&p, &near, &mut 0).is_ok() {
                    points.push(p);
                }
            }
        }
    }
    let expected: Vec<u64> = points
        .iter()
        .map(|p| {
            let rows = k.check::<false>(p, &near, &mut 0).unwrap();
            dexmap::condition::inverse_condition(&k.scaled_rows(&rows)).to_bits()
        })
        .collect();
    for len in [points.len(), points.len().saturating_sub(1), 5, 3, 1] {
        let len = len.min(points.len());
        let mut got = Vec::new();
        k.feasible_inverse_conditions(&points[..len], |v| got.push(v.to_bits()));
        assert_eq!(got, expected[..len], "{len} points");
    }
    points.len()
}

#[test]
fn feasible_inverse_conditions_in_lanes_equal_the_checked_ones() {
    let mut designs = draw(random_puu3, 11, 8);
    designs.extend(draw(common::random_delta, 1111, 8));
    designs.extend(preset_names().iter().map(|n| preset(n).unwrap()));
    let mut points = [0, 0];
    for design in &designs {
        let m = Mechanism::new(design);
        let Some(grid) = design_grid(&m, 40) else {
            continue;
        };
        match &m {
            Mechanism::Puu3(k) => points[0] += assert_feasible_inverse_conditions_exact(k, &grid),
            Mechanism::RotaryDelta(k) => {
                points[1] += assert_feasible_inverse_conditions_exact(k, &grid)
            }
        }
    }
    assert!(
        points.iter().all(|&n| n > 5_000),
        "feasible points (3-PUU, rotary delta): {points:?}"
    );
}

/// A ball that a constraint's surface cuts is never settled: the ball about a surface point
/// with a radius of a voxel holds points of both verdicts (checked), and the test says None.
#[test]
fn cell_test_leaves_balls_on_a_surface_open() {
    let mut rng = Rng(26);
    for name in ["paper-max-volume", "rotary-delta"] {
        let m = Mechanism::new(&preset(name).unwrap());
        let grid = design_grid(&m, 64).unwrap();
        let h = grid.voxel_size;
        let mut tested = 0;
        while tested < 100 {
            let Some((q, _, _)) = surface_point(&m, &grid, &mut rng, None) else {
                continue;
            };
            tested += 1;
            let settled = match &m {
                Mechanism::Puu3(k) => k.settle_cell(&q, h),
                Mechanism::RotaryDelta(k) => k.settle_cell(&q, h),
            };
            assert_eq!(
                settled, None,
                "{name}: ball on the surface at {q:?} settled"
            );
        }
    }
}

/// The rotary delta's assembly mode: balls about points where the working mode meets the upper
/// one (code 5), never settled across it. In these designs that border lies on the branch seam
/// p_z = 0 (where the working roots jump and the mode flips), which the cell test must keep out
/// of every ball it settles past the reach test.
#[test]
fn cell_test_never_settles_a_ball_across_the_assembly_mode() {
    let mut rng = Rng(5);
    let (mut settled, mut open) = (0, 0);
    for design in draw(common::random_delta, 55, 12) {
        let m = Mechanism::new(&design);
        let (Some(grid), Mechanism::RotaryDelta(k)) = (design_grid(&m, 64), &m) else {
            continue;
        };
        let (s, o) = brute_force_cells(k, &m, &grid, &mut rng, 100, Some(5));
        settled += s;
        open += o;
    }
    assert!(settled > 0 && open > 20, "settled {settled}, open {open}");
}

/// Every leaf of a JSON value by its dotted path.
fn leaves(v: &serde_json::Value, path: String, out: &mut Vec<(String, serde_json::Value)>) {
    match v {
        serde_json::Value::Object(map) => {
            for (k, x) in map {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                leaves(x, p, out);
            }
        }
        _ => out.push((path, v.clone())),
    }
}

/// `eval` on the CPU on grids past `HIERARCHICAL_MIN_VOXELS` is hierarchical, and `--dense`
/// gives the dense loop: every figure of the two reports the same but GDI (and the mixed
/// indices made from it, and the regions' mean 1/κ, to rounding), GDI within its error of the
/// dense one, an error that carries the quadrature's estimate (so above the dense one's). A
/// floor above 0 takes the dense loop either way: the two reports are then the same. With a
/// requirement, whose margins depend on the bad bins alone.
#[test]
fn eval_on_fine_grids_is_hierarchical_and_dense_on_request() {
    use dexmap::hierarchy::HIERARCHICAL_MIN_VOXELS;
    for (design, res, floor, extra) in [
        ("paper-max-volume", "256", "0", None),
        ("paper-max-volume", "256", "0.17", None),
        // The widest regions of a fixed height.
        (
            "paper-max-volume",
            "256",
            "0",
            Some(["--region-height", "0.4"]),
        ),
        ("rotary-delta", "384", "0", None),
    ] {
        let report = |dense: bool| {
            let mut args = vec![design, "--res", res, "--min-inv-cond", floor];
            args.extend(["--require", "cylinder=3,0.5"]);
            args.extend(extra.iter().flatten());
            if dense {
                args.push("--dense");
            }
            common::cli::eval_json(&args)
        };
        let (hier, dense) = (report(false), report(true));
        let what = format!("{design} at res {res}, floor {floor}, {extra:?}");
        assert!(
            hier["total_voxels"].as_u64().unwrap() > HIERARCHICAL_MIN_VOXELS,
            "{what}: the grid is too small to test the hierarchical path"
        );
        let (mut h, mut d) = (Vec::new(), Vec::new());
        leaves(&hier, String::new(), &mut h);
        leaves(&dense, String::new(), &mut d);
        assert_eq!(
            h.iter().map(|l| &l.0).collect::<Vec<_>>(),
            d.iter().map(|l| &l.0).collect::<Vec<_>>(),
            "{what}: keys"
        );
        let near = |a: &serde_json::Value, b: &serde_json::Value, tol: f64| {
            (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() <= tol
        };
        let gdi_err = hier["errors"]["gdi"].as_f64().unwrap();
        for ((key, a), (_, b)) in h.iter().zip(&d) {
            match key.as_str() {
                "seconds" | "voxels_per_second" => {}
                // A floor above 0 takes the dense loop on either path (it was no faster).
                "backend" if floor == "0" => assert_eq!(
                    a.as_str().unwrap(),
                    format!("{}, hierarchical", b.as_str().unwrap()),
                    "{what}"
                ),
                "gdi" => assert!(near(a, b, gdi_err), "{what}: gdi {a} vs dense {b}"),
                k if k.starts_with("mixed.") => assert!(near(a, b, gdi_err), "{what}: {k}"),
                // Above it with quadrature.
                "errors.gdi" | "errors.gdi_rel" if floor == "0" => assert!(
                    a.as_f64() > b.as_f64(),
                    "{what}: {key} {a} not above the dense {b}"
                ),
                k if k.ends_with("mean_inv_cond") && !a.is_null() => {
                    assert!(near(a, b, 1e-12), "{what}: {k} {a} vs dense {b}")
                }
                _ => assert_eq!(a, b, "{what}: {key}"),
            }
        }
        assert_eq!(
            hier["regions"]["required"]["answer"], "holds",
            "{what}: the required region is to be placed"
        );
    }
    // `bench` names what it timed.
    for (flag, hierarchical) in [(None, true), (Some("--dense"), false)] {
        let mut args = vec![
            "bench",
            "paper-max-volume",
            "--res",
            "256",
            "--backend",
            "cpu",
        ];
        args.extend(["--runs", "1", "--json"]);
        args.extend(flag);
        let v = common::cli::json_of(&args);
        let name = v["backend"].as_str().unwrap();
        assert_eq!(
            name.ends_with(", hierarchical"),
            hierarchical,
            "{flag:?}: {name}"
        );
    }
}
