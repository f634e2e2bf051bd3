//! Usable regions: known answers on synthetic workspaces, conservativeness against the f64 point
//! test, GPU = CPU within a voxel, requirements barely held and barely missed, convergence, and
//! bad `--require` input through the binary.
//!
//! In CI (`CI=true`) a missing adapter fails the GPU test; elsewhere it prints a line and passes.

use dexmap::backend::Backend;
use dexmap::design::{preset, Design};
use dexmap::evaluate::evaluate;
use dexmap::kinematics::{evaluate_point, Puu3, Vec3};
use dexmap::metrics::Metrics;
use dexmap::regions::{
    find_regions, Fix, LayerProfile, Profile, ProfileLayout, Region, RegionSpec, Requirement, Shape,
};
use dexmap::workspace::{Aabb, VoxelGrid};

mod common;
use common::cli::{dexmap, eval_json, exits, stdout_of};
use common::gpu::gpu;
use common::Rng;

/// The profile of a synthetic workspace `f` (Some(1/κ) where feasible) on `grid`, built voxel by
/// voxel through the same accumulator the CPU kernel uses.
fn synthetic_profile(grid: &VoxelGrid, f: impl Fn(&Vec3) -> Option<f64>) -> Profile {
    let layout = ProfileLayout::of(grid);
    let h = grid.voxel_size;
    let layers = (0..grid.dims[2]).map(|k| {
        let mut layer = LayerProfile::new(&layout);
        for j in 0..grid.dims[1] {
            let row = grid.centre(0, j, k);
            for i in 0..grid.dims[0] {
                let p = Vec3::new(row.x + f64::from(i) * h, row.y, row.z);
                match f(&p) {
                    Some(v) => layer.good(p.x, p.y, v),
                    None => layer.bad(p.x, p.y),
                }
            }
        }
        layer
    });
    LayerProfile::stack(layout, layers.collect::<Vec<_>>())
}

fn grid_over(min: [f64; 3], max: [f64; 3], res: u32) -> VoxelGrid {
    VoxelGrid::covering(&Aabb { min, max }, res)
}

/// A solid cylinder of radius 2 for z in [1, 3], with 1/κ = z / 4: the largest usable cylinder
/// is the solid itself, the largest box the square inscribed in its disc, and the mean and
/// minimum 1/κ are known.
#[test]
fn synthetic_cylinder_has_the_known_regions() {
    let grid = grid_over([-2.5, -2.5, 0.5], [2.5, 2.5, 3.5], 100);
    let h = grid.voxel_size;
    let solid =
        |p: &Vec3| (p.x * p.x + p.y * p.y <= 4.0 && (1.0..=3.0).contains(&p.z)).then(|| p.z / 4.0);
    let profile = synthetic_profile(&grid, solid);
    let r = find_regions(&profile, &grid, &RegionSpec::default());
    let c = r.cylinder;
    assert!((c.width - 4.0).abs() <= h, "diameter {} (h = {h})", c.width);
    assert!((c.height - 2.0).abs() <= h, "height {}", c.height);
    assert!(
        (c.z_lo - 1.0).abs() <= h && (c.z_hi - 3.0).abs() <= h,
        "{c:?}"
    );
    let expected_v = std::f64::consts::PI * 4.0 * 2.0;
    assert!(
        (c.volume - expected_v).abs() <= 0.08 * expected_v,
        "V {}",
        c.volume
    );
    // 1/κ = z/4 is uniform in z over the solid: mean 0.5, minimum at the lowest layer.
    assert!(
        (c.mean_inv_cond - 0.5).abs() <= h / 4.0,
        "{}",
        c.mean_inv_cond
    );
    assert!(
        (c.min_inv_cond - 0.25).abs() <= h / 4.0,
        "{}",
        c.min_inv_cond
    );
    // The box: a square of half-width 2/√2 = √2 in the disc. Its corners meet the circle on
    // the diagonal, where the nearest bad centre can lie up to h/√2 further out in max(|x|, |y|).
    let b = r.cuboid;
    assert!(
        (b.width - 2.0 * 2f64.sqrt()).abs() <= 1.5 * h,
        "box width {}",
        b.width
    );
    assert!((b.height - 2.0).abs() <= h);
    // Every centre of the reported regions is good.
    assert!(c.voxels > 0 && b.voxels > 0 && b.voxels < c.voxels);
}

/// A cone of base radius 3 at z = 3 narrowing to 0 at z = 0: the largest inscribed cylinder has
/// radius 2/3 of the base and a third of the height, volume (4/27)·π·R²·H.
#[test]
fn synthetic_cone_has_the_known_largest_cylinder() {
    let grid = grid_over([-3.2, -3.2, -0.2], [3.2, 3.2, 3.2], 128);
    let h = grid.voxel_size;
    let cone = |p: &Vec3| {
        let r = (p.x * p.x + p.y * p.y).sqrt();
        (p.z >= 0.0 && p.z <= 3.0 && r <= p.z).then_some(0.5)
    };
    let c = find_regions(
        &synthetic_profile(&grid, cone),
        &grid,
        &RegionSpec::default(),
    )
    .cylinder;
    let expected = 4.0 / 27.0 * std::f64::consts::PI * 9.0 * 3.0;
    assert!(
        (c.volume - expected).abs() <= 0.05 * expected,
        "V {} vs {expected}",
        c.volume
    );
    assert!((c.width - 4.0).abs() <= 3.0 * h, "diameter {}", c.width);
    assert!((c.height - 1.0).abs() <= 3.0 * h, "height {}", c.height);
    assert!((c.z_hi - 3.0).abs() <= h);
    // Fixing one dimension: the widest cylinder of height 1.5 has radius 1.5; the tallest of
    // diameter 2 reaches from z = 1 to 3.
    let fixed = |fix| {
        find_regions(
            &synthetic_profile(&grid, cone),
            &grid,
            &RegionSpec {
                fix: Some(fix),
                ..RegionSpec::default()
            },
        )
        .cylinder
    };
    let wide = fixed(Fix::Height(1.5));
    assert!(
        (wide.width - 3.0).abs() <= 2.0 * h && wide.height == 1.5,
        "{wide:?}"
    );
    let tall = fixed(Fix::Width(2.0));
    assert!(
        (tall.height - 2.0).abs() <= 2.0 * h && tall.width == 2.0,
        "{tall:?}"
    );
}

/// A requirement against a synthetic solid: inside by a voxel holds, outside by a voxel misses,
/// and the margins say by how much.
#[test]
fn synthetic_requirement_margins() {
    let grid = grid_over([-2.5, -2.5, 0.5], [2.5, 2.5, 3.5], 100);
    let h = grid.voxel_size;
    let solid =
        |p: &Vec3| (p.x * p.x + p.y * p.y <= 4.0 && (1.0..=3.0).contains(&p.z)).then_some(0.7);
    let profile = synthetic_profile(&grid, solid);
    let fit = |text: &str| {
        let spec = RegionSpec {
            require: Some(Requirement::parse(text, "").unwrap()),
            ..RegionSpec::default()
        };
        find_regions(&profile, &grid, &spec).required.unwrap()
    };
    let inside = fit(&format!("cylinder={},{}", 4.0 - 2.0 * h, 2.0 - 2.0 * h));
    assert!(inside.holds);
    assert!(
        inside.margins.width_margin > 0.0 && inside.margins.width_margin <= 3.0 * h,
        "{inside:?}"
    );
    assert!(inside.margins.height_margin > 0.0 && inside.margins.height_margin <= 3.0 * h);
    assert!((inside.placed.mean_inv_cond - 0.7).abs() < 1e-12);
    let wider = fit(&format!("cylinder={},1", 4.0 + 2.0 * h));
    assert!(
        !wider.holds && wider.margins.width_margin < 0.0,
        "{wider:?}"
    );
    let taller = fit(&format!("box=1,{}", 2.0 + 2.0 * h));
    // No box of that height fits at all: both margins are negative.
    assert!(
        !taller.holds && taller.margins.height_margin < 0.0 && taller.margins.width_margin < 0.0,
        "{taller:?}"
    );
    let taller_ok = fit(&format!("box=1,{}", 2.0 - 2.0 * h));
    assert!(
        taller_ok.holds && taller_ok.margins.width_margin > 1.0,
        "{taller_ok:?}"
    );
}

/// Regression: a workspace with no good centre has no region, even though the innermost bin
/// (r < h/4) holds no lattice centre and so no bad one either; a required region narrower than a
/// voxel does not "fit" in nothing.
#[test]
fn no_good_centre_means_no_region() {
    let grid = grid_over([-2.0, -2.0, 0.0], [2.0, 2.0, 4.0], 64);
    let h = grid.voxel_size;
    let profile = synthetic_profile(&grid, |_| None);
    let spec = RegionSpec {
        require: Some(Requirement {
            shape: Shape::Cylinder,
            width: 0.4 * h,
            height: 2.0,
        }),
        ..RegionSpec::default()
    };
    let r = find_regions(&profile, &grid, &spec);
    for region in [r.cylinder, r.cuboid] {
        assert_eq!(region, Region::default(), "{region:?}");
    }
    assert!(!r.required.unwrap().holds);
}

/// A spread of real designs: §7's ranges, some with θ ≠ 0, and the presets.
fn designs() -> Vec<Design> {
    let mut rng = Rng(808);
    let mut out = vec![
        preset("paper-max-volume").unwrap(),
        preset("paper-max-sur").unwrap(),
        preset("linear-delta").unwrap(),
    ];
    while out.len() < 24 {
        let a = rng.range(1.0, 4.0);
        let b = rng.range(0.5, a - 0.3);
        let l = rng.range(1.5, 4.0);
        let alpha = rng.range(0.0, 105.0);
        let theta = if out.len() % 4 == 0 {
            rng.range(-30.0, 30.0)
        } else {
            0.0
        };
        let d = Design::from_ratios("r", a, b, l, alpha, theta, 2.0, 20.0).unwrap();
        let m = evaluate(
            &Backend::Cpu,
            std::slice::from_ref(&d),
            24,
            &[],
            &RegionSpec::default(),
        )
        .unwrap();
        if m[0].regions.cylinder.voxels > 0 {
            out.push(d);
        }
    }
    out
}

/// Uniform points inside a region (cylinder or box), with their depth below its surface.
fn points_in(shape: Shape, r: &Region, rng: &mut Rng, n: usize) -> Vec<(Vec3, f64)> {
    let half = 0.5 * r.width;
    let mut out = Vec::new();
    while out.len() < n {
        let (x, y) = (rng.range(-half, half), rng.range(-half, half));
        let side = match shape {
            Shape::Cylinder => half - (x * x + y * y).sqrt(),
            Shape::Box => half - x.abs().max(y.abs()),
        };
        if side < 0.0 {
            continue;
        }
        let z = rng.range(r.z_lo, r.z_hi);
        let depth = side.min(z - r.z_lo).min(r.z_hi - z);
        out.push((Vec3::new(x, y, z), depth));
    }
    out
}

/// Points of a reported region more than one voxel inside its surface pass the f64 point test
/// (and meet the dexterity floor).
#[test]
fn regions_are_conservative_to_within_a_voxel() {
    let mut rng = Rng(42);
    let mut checked = 0;
    for d in designs() {
        let m = Puu3::new(&d);
        for k in [0.0, 0.25] {
            let spec = RegionSpec {
                min_inv_cond: k,
                ..RegionSpec::default()
            };
            let met =
                &evaluate(&Backend::Cpu, std::slice::from_ref(&d), 48, &[], &spec).unwrap()[0];
            let h = met.voxel_size;
            for (shape, r) in [
                (Shape::Cylinder, met.regions.cylinder),
                (Shape::Box, met.regions.cuboid),
            ] {
                if r.voxels == 0 {
                    continue;
                }
                assert!(
                    r.min_inv_cond >= k,
                    "{}: {shape:?} min 1/κ {} < {k}",
                    d,
                    r.min_inv_cond
                );
                assert!(r.mean_inv_cond >= r.min_inv_cond);
                for (p, depth) in points_in(shape, &r, &mut rng, 200) {
                    if depth <= h {
                        continue;
                    }
                    checked += 1;
                    match evaluate_point(&m, &p) {
                        Ok(v) => assert!(v >= k, "{d}: {shape:?} point {p:?} has 1/κ {v} < {k}"),
                        Err(e) => panic!("{d}: {shape:?} point {p:?} ({depth} deep) fails: {e:?}"),
                    }
                }
            }
        }
    }
    assert!(checked > 5000, "only {checked} points checked");
}

/// The widest region of a fixed height converges: res 48 and res 96 agree within two voxels
/// of res 48.
#[test]
fn fixed_height_regions_converge_with_resolution() {
    for name in ["paper-max-volume", "paper-max-sur", "linear-delta"] {
        let d = preset(name).unwrap();
        let coarse0 = &evaluate(
            &Backend::Cpu,
            std::slice::from_ref(&d),
            48,
            &[],
            &RegionSpec::default(),
        )
        .unwrap()[0];
        let spec = RegionSpec {
            fix: Some(Fix::Height(
                0.5 * coarse0
                    .regions
                    .cylinder
                    .height
                    .max(coarse0.voxel_size * 4.0),
            )),
            ..RegionSpec::default()
        };
        let at = |res| {
            evaluate(&Backend::Cpu, std::slice::from_ref(&d), res, &[], &spec)
                .unwrap()
                .remove(0)
        };
        let (coarse, fine) = (at(48), at(96));
        let h = coarse.voxel_size;
        for (a, b) in [
            (coarse.regions.cylinder, fine.regions.cylinder),
            (coarse.regions.cuboid, fine.regions.cuboid),
        ] {
            assert!(a.voxels > 0 && b.voxels > 0, "{name}");
            assert!(
                (a.width - b.width).abs() <= 2.0 * h,
                "{name}: {} vs {}",
                a.width,
                b.width
            );
            assert!((a.mean_inv_cond - b.mean_inv_cond).abs() < 0.02, "{name}");
        }
    }
}

/// Width and height within one voxel; where the two backends picked the same run, the
/// statistics agree to f32 accuracy.
fn assert_close(what: &str, g: &Region, c: &Region, h: f64) {
    assert_eq!(g.voxels == 0, c.voxels == 0, "{what}: {g:?} vs {c:?}");
    assert!(
        (g.width - c.width).abs() <= h * 1.0001,
        "{what}: width {} vs {}",
        g.width,
        c.width
    );
    assert!(
        (g.height - c.height).abs() <= h * 1.0001,
        "{what}: height {} vs {}",
        g.height,
        c.height
    );
    if g.width == c.width && g.z_lo == c.z_lo && g.height == c.height {
        assert!(
            (g.mean_inv_cond - c.mean_inv_cond).abs() < 1e-3,
            "{what}: mean {g:?} vs {c:?}"
        );
        assert!(
            (g.min_inv_cond - c.min_inv_cond).abs() < 1e-3,
            "{what}: min {g:?} vs {c:?}"
        );
    }
}

/// GPU (lavapipe in CI) and CPU give the same regions to within a voxel, for the fixed-height
/// and fixed-width variants and a requirement, with and without a dexterity floor. (The
/// largest-volume region can jump between two runs of nearly equal volume when one layer's
/// bin differs by rounding, so it is compared by volume.)
#[test]
fn gpu_and_cpu_regions_agree_within_a_voxel() {
    let Some(gpu) = gpu() else { return };
    let designs = designs();
    for k in [0.0, 0.2] {
        let plain = RegionSpec {
            min_inv_cond: k,
            ..RegionSpec::default()
        };
        let on = |b: &Backend, spec: &RegionSpec| -> Vec<Metrics> {
            evaluate(b, &designs, 40, &[], spec).unwrap()
        };
        let (g0, c0) = (on(gpu, &plain), on(&Backend::Cpu, &plain));
        for (g, c) in g0.iter().zip(&c0) {
            for (a, b) in [
                (g.regions.cylinder, c.regions.cylinder),
                (g.regions.cuboid, c.regions.cuboid),
            ] {
                let tol = 0.1 * b.volume + 1e-12;
                assert!(
                    (a.volume - b.volume).abs() <= tol,
                    "{}: V {} vs {}",
                    c.design,
                    a.volume,
                    b.volume
                );
            }
        }
        for (i, c) in c0.iter().enumerate() {
            if c.regions.cylinder.voxels == 0 {
                continue;
            }
            let h = c.voxel_size;
            let cyl = c.regions.cylinder;
            for spec in [
                RegionSpec {
                    fix: Some(Fix::Height(cyl.height)),
                    ..plain
                },
                RegionSpec {
                    fix: Some(Fix::Width(cyl.width)),
                    require: Some(Requirement {
                        shape: Shape::Box,
                        width: 0.5 * cyl.width,
                        height: cyl.height,
                    }),
                    ..plain
                },
            ] {
                let d = std::slice::from_ref(&designs[i]);
                let g = &evaluate(gpu, d, 40, &[], &spec).unwrap()[0];
                let c = &evaluate(&Backend::Cpu, d, 40, &[], &spec).unwrap()[0];
                assert_close(
                    &format!("{} cylinder {spec:?}", c.design),
                    &g.regions.cylinder,
                    &c.regions.cylinder,
                    h,
                );
                assert_close(
                    &format!("{} box {spec:?}", c.design),
                    &g.regions.cuboid,
                    &c.regions.cuboid,
                    h,
                );
                if let (Some(gf), Some(cf)) = (g.regions.required, c.regions.required) {
                    assert!(
                        (gf.margins.width_margin - cf.margins.width_margin).abs() <= h * 1.0001,
                        "{}",
                        c.design
                    );
                    assert!(
                        (gf.margins.height_margin - cf.margins.height_margin).abs() <= h * 1.0001,
                        "{}",
                        c.design
                    );
                }
            }
        }
    }
}

/// The linear-delta printer barely holds a build cylinder 5 % narrower than its widest one of
/// that height (measured at res 256), and barely misses one 5 % wider; both are results (exit 0).
#[test]
fn requirement_barely_held_and_barely_missed() {
    let fine = eval_json(&["linear-delta", "--res", "256", "--region-height", "150"]);
    let widest = fine["regions"]["cylinder"]["width"].as_f64().unwrap();
    assert!(widest > 50.0, "{widest}");
    for (factor, holds) in [(0.95, true), (1.05, false)] {
        let req = format!("cylinder={},150", factor * widest);
        let v = eval_json(&["linear-delta", "--res", "128", "--require", &req]);
        let fit = &v["regions"]["required"];
        assert_eq!(fit["holds"], holds, "{req}: {fit}");
        let margin = fit["width_margin"].as_f64().unwrap();
        assert_eq!(margin >= 0.0, holds, "{req}: {fit}");
        assert!(margin.abs() < 0.1 * widest, "{req}: {fit}");
    }
    // The text says it in the design's unit.
    let text = stdout_of(&[
        "eval",
        "linear-delta",
        "--backend",
        "cpu",
        "--require",
        "cylinder=80,100",
    ]);
    assert!(
        text.contains("cylinder Ø") && text.contains(" mm × ") && text.contains(" L,"),
        "{text}"
    );
    assert!(text.contains("cylinder=80,100: holds"), "{text}");
}

/// Bad region settings are refused with the field named and exit 2, from flags and from files.
#[test]
fn bad_region_settings_exit_2_naming_the_field() {
    for (args, field) in [
        (vec!["--require", "sphere=1,2"], "require"),
        (vec!["--require", "cylinder=1"], "require"),
        (vec!["--require", "cylinder=0,1"], "require"),
        (vec!["--require", "box=1,inf"], "require"),
        (vec!["--require", "cylinder=a,1"], "require"),
        (vec!["--min-inv-cond", "1.5"], "min_inv_cond"),
        (vec!["--min-inv-cond", "nan"], "min_inv_cond"),
        (vec!["--region-height", "-1"], "region_height"),
        (vec!["--region-width", "0"], "region_width"),
    ] {
        exits(
            dexmap().args(["eval", "--backend", "cpu"]).args(&args),
            2,
            &[field],
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let design = dir.path().join("d.toml");
    std::fs::write(
        &design,
        "a = 6\nb = 4\nl = 8\nalpha = 75\nstroke = 2\nrequire = \"cylinder=1,x\"\n",
    )
    .unwrap();
    exits(
        dexmap().args(["eval", "--backend", "cpu"]).arg(&design),
        2,
        &["require", "line 6"],
    );
    let grid = dir.path().join("g.toml");
    std::fs::write(
        &grid,
        "a = [2, 3]\nrequire = \"box=1,1\"\nminimize = \"volume\"\n",
    )
    .unwrap();
    exits(
        dexmap()
            .args(["sweep", "--backend", "cpu", "--out"])
            .arg(dir.path().join("o"))
            .arg(&grid),
        2,
        &["minimize", "line 3"],
    );
    exits(
        dexmap()
            .args(["sweep", "--backend", "cpu", "--minimize", "a", "--out"])
            .arg(dir.path().join("p")),
        2,
        &["--require"],
    );
    // The grid file's objective without its requirement, and one naming a length the grid's
    // mechanism lacks: the same checks as the flag's (one function for the CLI and Python).
    let unranked = dir.path().join("u.toml");
    std::fs::write(&unranked, "a = [2, 3]\nminimize = \"a + l\"\n").unwrap();
    exits(
        dexmap()
            .args(["sweep", "--backend", "cpu", "--out"])
            .arg(dir.path().join("q"))
            .arg(&unranked),
        2,
        &["--minimize ranks", "--require"],
    );
    exits(
        dexmap()
            .args(["sweep", "--backend", "cpu", "--require", "cylinder=1,1"])
            .args(["--minimize", "forearm", "--out"])
            .arg(dir.path().join("r")),
        2,
        &["has no length 'forearm'", "a, b, l, stroke"],
    );
}
