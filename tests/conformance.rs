//! What every mechanism must pass, written once over the list [`MECHANISMS`]: FK(IK(p)) = p at
//! random feasible points, evaluation by halves equal to the whole grid, the GPU equal to the CPU
//! (by halves too), the near test of the error estimates flagging every voxel the boundary cuts,
//! a small calibration of the error estimates, and eval, ik, fk, render, export and bench of its
//! preset through the binary.
//!
//! A new mechanism is one more entry in the list (a test fails until it has one); what is its
//! own (its model's worked numbers, its reasons' meaning) stays in its own file.

use dexmap::backend::Backend;
use dexmap::cpu::reduce_with_symmetry;
use dexmap::design::{preset, Design};
use dexmap::evaluate::{design_grid, evaluate};
use dexmap::kinematics::{ForwardSolutions, Vec3};
use dexmap::mechanism::{rotary_delta, Mechanism, MechanismKind};
use dexmap::regions::{find_regions, RegionSpec};
use serde_json::Value;

mod common;
use common::cli::{dexmap, json_of, nulls, run_ok};
use common::Rng;

/// One mechanism as the suite tests it.
struct Subject {
    kind: MechanismKind,
    /// Its presets; the binary's tests run the first.
    presets: &'static [&'static str],
    /// A random design over wide ranges (it may not be assembled).
    random: fn(&mut Rng) -> Design,
    /// A random design whose workspace is mirror symmetric in y (evaluated by halves).
    symmetric: fn(&mut Rng) -> Design,
    /// Its fail reasons' keys, in the order of `eval --json`.
    reasons: &'static [&'static str],
    /// The joint values at p on the working branch; None where a limb cannot reach p.
    ik: fn(&Mechanism, &Vec3) -> Option<[f64; 3]>,
    /// The platform positions of joint values, the working one first.
    fk: fn(&Mechanism, [f64; 3]) -> ForwardSolutions,
    /// `ik --json`'s key for the joint values, and the flag `fk` takes them by.
    joints: (&'static str, &'static str),
}

const MECHANISMS: &[Subject] = &[
    Subject {
        kind: MechanismKind::Puu3,
        presets: &["paper-max-volume", "paper-max-sur", "linear-delta"],
        random: |rng| common::random_section7(rng, "random"),
        // θ = 0 over §7's ranges with b < a.
        symmetric: |rng| {
            let a = rng.range(1.0, 4.0);
            let (b, l, alpha) = (
                rng.range(0.5, a),
                rng.range(1.5, 4.0),
                rng.range(0.0, 105.0),
            );
            Design::from_ratios("mirrored", a, b, l, alpha, 0.0, 2.0, 20.0).unwrap()
        },
        reasons: &[
            "cone_axis1",
            "cone_axis2",
            "no_ik",
            "stroke_high",
            "stroke_low",
        ],
        ik: |m, p| {
            let m = m.as_puu3().unwrap();
            let poses = dexmap::kinematics::inverse_kinematics_all(m, p);
            poses
                .iter()
                .all(Option::is_some)
                .then(|| poses.map(|q| q.unwrap().d))
        },
        fk: |m, d| dexmap::kinematics::forward_kinematics(m.as_puu3().unwrap(), d),
        joints: ("d", "--d"),
    },
    Subject {
        kind: MechanismKind::RotaryDelta,
        presets: &["rotary-delta"],
        random: common::random_delta,
        // The rotary delta is mirror symmetric for any design.
        symmetric: common::random_delta,
        reasons: &[
            "angle_high",
            "angle_low",
            "ball_joint",
            "no_ik",
            "upper_mode",
        ],
        ik: |m, p| {
            let Mechanism::RotaryDelta(m) = m else {
                unreachable!()
            };
            let poses = rotary_delta::inverse_kinematics_all(m, p);
            poses
                .iter()
                .all(Option::is_some)
                .then(|| poses.map(|q| q.unwrap().angle()))
        },
        fk: |m, angles| {
            let Mechanism::RotaryDelta(m) = m else {
                unreachable!()
            };
            rotary_delta::forward_kinematics(m, angles)
        },
        joints: ("angles_deg", "--angles"),
    },
];

impl Subject {
    fn presets(&self) -> Vec<Design> {
        self.presets.iter().map(|n| preset(n).unwrap()).collect()
    }

    /// Its presets and `count` random designs of `make`.
    fn with_presets(&self, make: fn(&mut Rng) -> Design, seed: u64, count: usize) -> Vec<Design> {
        let mut designs = self.presets();
        designs.extend(common::draw(make, seed, count));
        designs
    }
}

/// The largest edge of a box.
fn size(b: &dexmap::workspace::Aabb) -> f64 {
    b.extent().into_iter().fold(0.0, f64::max)
}

/// A uniform random point of a box.
fn point_in(b: &dexmap::workspace::Aabb, rng: &mut Rng) -> Vec3 {
    Vec3::from_fn(|k, _| rng.range(b.min[k], b.max[k]))
}

/// Adding a mechanism to dexmap without adding it here fails.
#[test]
fn every_mechanism_is_in_the_list() {
    let listed: Vec<MechanismKind> = MECHANISMS.iter().map(|s| s.kind).collect();
    assert_eq!(listed, MechanismKind::ALL);
    for s in MECHANISMS {
        let mut keys: Vec<&str> = s.kind.reasons().iter().map(|r| r.key).collect();
        keys.sort_unstable();
        assert_eq!(keys, s.reasons, "{}", s.kind);
        for d in s.presets() {
            assert_eq!(d.mechanism, s.kind, "{}", d.name);
        }
    }
}

/// FK(IK(p)) = p at random feasible points of the presets and of random designs, sampled over
/// their provable boxes: every limb reaches a feasible point, and it is the working (first)
/// solution of its own joint values, to 1e-9 of the box.
#[test]
fn fk_of_ik_is_every_feasible_point() {
    for s in MECHANISMS {
        let mut rng = Rng(0x1f);
        let mut checked = 0;
        for d in s.with_presets(s.random, 0xf1c, 12) {
            let m = Mechanism::new(&d);
            let Some(b) = m.workspace_box() else { continue };
            let tol = 1e-9 * size(&b);
            for _ in 0..2000 {
                let p = point_in(&b, &mut rng);
                if m.evaluate_point(&p).is_err() {
                    continue;
                }
                let q = (s.ik)(&m, &p)
                    .unwrap_or_else(|| panic!("{}: a limb cannot reach feasible {p:?}", d.name));
                let ForwardSolutions::Points(sols) = (s.fk)(&m, q) else {
                    panic!(
                        "{}: FK of IK({p:?}) = {q:?} has no isolated solution",
                        d.name
                    );
                };
                let off = (sols[0] - p).norm();
                assert!(
                    off <= tol,
                    "{}: feasible {p:?} is off the working FK solution of {q:?} by {off:e}: {sols:?}",
                    d.name
                );
                checked += 1;
            }
        }
        assert!(checked > 1000, "{}: only {checked} feasible points", s.kind);
    }
}

/// Evaluation by halves (`dexmap::symmetry`) gives what every voxel gives, up to rounding: the
/// feasible count, Σ1/κ, max|p_z|, the boundary and error-estimate sums, the usable regions, and
/// the fail counts reason by reason (a twin counts its own), for the presets and random
/// mirror-symmetric designs.
#[test]
fn halves_give_what_every_voxel_gives() {
    let spec = RegionSpec {
        min_inv_cond: 0.2,
        ..RegionSpec::default()
    };
    for s in MECHANISMS {
        let designs = s.with_presets(s.symmetric, 0x5e11, 12);
        let mut checked = 0;
        for d in &designs {
            let m = Mechanism::new(d);
            let Some(grid) = design_grid(&m, 40) else {
                continue;
            };
            assert!(
                dexmap::symmetry::mirrored(&m, &grid),
                "{d}: grid not centred"
            );
            let (half, hp) = reduce_with_symmetry(&m, &grid, spec.min_inv_cond, true);
            let (full, fp) = reduce_with_symmetry(&m, &grid, spec.min_inv_cond, false);
            if full.feasible == 0 {
                assert_eq!(half.feasible, 0);
                continue;
            }
            checked += 1;
            let name = &d.name;
            assert_eq!(half.feasible, full.feasible, "{name}");
            assert_eq!(half.boundary_feasible, full.boundary_feasible, "{name}");
            assert_eq!(half.max_abs_z, full.max_abs_z, "{name}");
            let rel = (half.sum_inv_cond - full.sum_inv_cond).abs() / full.sum_inv_cond;
            assert!(
                rel < 1e-9,
                "{name}: Σ1/κ {} vs {}",
                half.sum_inv_cond,
                full.sum_inv_cond
            );
            assert_eq!(half.refined_voxels, full.refined_voxels, "{name}");
            assert!(
                (half.fraction_excess - full.fraction_excess).abs() < 1e-9,
                "{name}"
            );
            // Reason by reason too: a twin counts its own reason (limbs 2 and 3 traded). Seen
            // when tried as a new user: the linear delta's no-IK count was 1414 by halves
            // against 795.
            assert_eq!(half.fail_counts, full.fail_counts, "{name}");
            assert_eq!(half.feasible_cells, full.feasible_cells, "{name}");
            let (hr, fr) = (
                find_regions(&hp, &grid, &spec),
                find_regions(&fp, &grid, &spec),
            );
            assert_eq!(hr.cylinder.voxels, fr.cylinder.voxels, "{name}");
            assert_eq!(hr.cuboid.width, fr.cuboid.width, "{name}");
            assert!((hr.cylinder.mean_inv_cond - fr.cylinder.mean_inv_cond).abs() < 1e-9);
            // (a mirrored centre equals the grid's own to within an ulp, and so does its 1/κ)
            assert!(
                (hr.cylinder.min_inv_cond - fr.cylinder.min_inv_cond).abs() < 1e-12,
                "{name}"
            );
            assert!(
                (hr.cuboid.min_inv_cond - fr.cuboid.min_inv_cond).abs() < 1e-12,
                "{name}"
            );
        }
        assert!(
            checked * 4 >= designs.len() * 3,
            "{}: only {checked} of {} designs with a workspace",
            s.kind,
            designs.len()
        );
    }
}

/// The GPU's halves agree with its whole grids as the CPU's do (lavapipe in CI, failing there
/// rather than skipping when no adapter exists).
#[test]
fn gpu_halves_give_what_every_voxel_gives() {
    let Some(Backend::Gpu(gpu)) = common::gpu::gpu() else {
        return;
    };
    let spec = RegionSpec {
        min_inv_cond: 0.2,
        ..RegionSpec::default()
    };
    for s in MECHANISMS {
        let mechanisms: Vec<Mechanism> = s
            .with_presets(s.symmetric, 0x5e11, 12)
            .iter()
            .map(Mechanism::new)
            .collect();
        let jobs: Vec<(&Mechanism, dexmap::workspace::VoxelGrid)> = mechanisms
            .iter()
            .filter_map(|m| Some((m, design_grid(m, 40)?)))
            .collect();
        let limit = gpu.max_workgroups_per_dispatch();
        let half = gpu.reduce_with(&jobs, &spec, limit, true).unwrap();
        let full = gpu.reduce_with(&jobs, &spec, limit, false).unwrap();
        for (((h, hr), (f, fr)), (m, grid)) in half.iter().zip(&full).zip(&jobs) {
            let name = format!("{:?} {:?}", m.kind(), grid.dims);
            // f32 on both sides: a voxel within rounding of a limit may differ from its twin.
            assert!(
                h.feasible.abs_diff(f.feasible) <= 2 + f.feasible / 2000,
                "{name}: {} vs {}",
                h.feasible,
                f.feasible
            );
            if f.feasible > 0 {
                let (hg, fg) = (
                    h.sum_inv_cond / h.feasible as f64,
                    f.sum_inv_cond / f.feasible as f64,
                );
                assert!((hg - fg).abs() < 1e-4, "{name}: GDI {hg} vs {fg}");
                assert_eq!(h.max_abs_z, f.max_abs_z, "{name}");
                assert_eq!(h.feasible_cells, f.feasible_cells, "{name}");
                assert!(
                    h.refined_voxels.abs_diff(f.refined_voxels) <= 4 + f.refined_voxels / 50,
                    "{name}"
                );
                assert!(
                    hr.cylinder.voxels.abs_diff(fr.cylinder.voxels) <= 2 + fr.cylinder.voxels / 100,
                    "{name}"
                );
            }
            assert_eq!(
                h.fail_counts.iter().sum::<u64>() + h.feasible,
                f.fail_counts.iter().sum::<u64>() + f.feasible,
                "{name}"
            );
            // Each reason within what the voxels that f32 classifies otherwise can move.
            for (r, (a, b)) in h.fail_counts.iter().zip(&f.fail_counts).enumerate() {
                assert!(
                    a.abs_diff(*b) <= 2 + b / 2000,
                    "{name}: reason {} {a} vs {b}",
                    r + 1
                );
            }
        }
    }
}

/// The GPU against the f64 CPU reference (`common::gpu::gpu_matches_cpu`: voxel by voxel, V,
/// GDI and the error estimates), for the presets and random designs over wide ranges at res 40.
#[test]
fn gpu_matches_cpu() {
    let Some(gpu) = common::gpu::gpu() else {
        return;
    };
    for s in MECHANISMS {
        let designs = s.with_presets(s.random, 0xd31a, 24);
        let checked = common::gpu::gpu_matches_cpu(gpu, &designs, 40);
        assert!(
            checked * 4 >= designs.len() * 3,
            "{}: only {checked} of {} designs had a workspace",
            s.kind,
            designs.len()
        );
    }
}

/// The near test of the error estimates never misses: at random points of the provable boxes of
/// the presets and random designs, for voxels from fine (1/160 of the box) to coarse (1/10), it
/// leaves the centre's class as it is, flags every voxel whose eight sub-points are not all on
/// the centre's side, and the share the kernel takes for a flagged voxel is the one with every
/// sub-point tested; at the coarsest size a share from the flagged surfaces' planes (the
/// 3-PUU's) may misjudge the odd voxel where a surface bends within it, one in a hundred at most.
#[test]
fn near_test_flags_every_voxel_the_boundary_cuts() {
    for s in MECHANISMS {
        let mut rng = Rng(0x5ab);
        for d in s.with_presets(s.random, 0x5ab, 4) {
            let m = Mechanism::new(&d);
            let Some(b) = m.workspace_box() else { continue };
            let mut cut = 0;
            for (fraction, coarse) in [(160.0, false), (40.0, false), (10.0, true)] {
                let h = size(&b) / fraction;
                let points: Vec<Vec3> = (0..20_000).map(|_| point_in(&b, &mut rng)).collect();
                let mut tally = common::near::Tally::default();
                let what = format!("{} h {h}", d.name);
                for v in common::near::verdicts(&m, h, &points) {
                    tally.judge(&v, coarse, &what);
                }
                assert!(
                    tally.misjudged * 100 <= tally.flagged,
                    "{what}: {} of {} flagged voxels got another share",
                    tally.misjudged,
                    tally.flagged
                );
                cut += tally.cut;
            }
            assert!(cut > 100, "{}: only {cut} voxels near the boundary", d.name);
        }
    }
}

/// The error estimates hold for every mechanism: at res 48 the res-160 volume and GDI lie within
/// the stated intervals (widened by the fine grid's own) for at least 90 % (V) and 85 % (GDI) of
/// random designs, and the intervals are not vacuous: their median is at most 8 times the median
/// difference. (The 3-PUU's full calibration, over 120 designs against shifted fine grids, is in
/// tests/errors.rs.)
#[test]
fn error_estimates_cover_a_finer_grid() {
    for s in MECHANISMS {
        let designs = common::draw(s.random, 0xca11b, 24);
        let at = |res: u32| evaluate(&Backend::Cpu, &designs, res, &[0.5], &RegionSpec::default());
        let (coarse, fine) = (at(48).unwrap(), at(160).unwrap());
        let (mut judged, mut covered_v, mut covered_g) = (0, 0, 0);
        let (mut widths, mut errors) = (Vec::new(), Vec::new());
        for (c, f) in coarse.iter().zip(&fine) {
            if c.under_resolved || f.feasible_voxels == 0 {
                continue;
            }
            judged += 1;
            // The fine value has its own error: the coarse interval covers the truth if it
            // holds the fine value within the fine error.
            let dv = (c.volume - f.volume).abs();
            covered_v += usize::from(dv <= c.errors.volume + f.errors.volume);
            covered_g += usize::from((c.gdi - f.gdi).abs() <= c.errors.gdi + f.errors.gdi);
            widths.push(c.errors.volume_rel);
            errors.push(dv / f.volume);
        }
        let kind = s.kind;
        assert!(
            judged >= 12,
            "{kind}: only {judged} designs resolved at res 48"
        );
        assert!(
            covered_v * 10 >= judged * 9,
            "{kind}: V covered for {covered_v} of {judged}"
        );
        // GDI's interval is the 3-PUU's calibration: for the delta it holds less often (14 of
        // 16 once, where two designs have a feature at res 48 whose 1/κ differs from the rest).
        assert!(
            covered_g * 100 >= judged * 85,
            "{kind}: GDI covered for {covered_g} of {judged}"
        );
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (w, e) = (median(&mut widths), median(&mut errors));
        assert!(
            w <= 8.0 * e,
            "{kind}: median ± {w:.2e} of V against a median difference of {e:.2e}"
        );
    }
}

/// A point a little off the preset's home pose, feasible.
fn off_home(m: &Mechanism) -> Vec3 {
    let home = m.home().expect("the preset has a home pose");
    let step = 0.03 * size(&m.workspace_box().unwrap());
    let p = home + step * Vec3::new(1.0, -0.5, 0.3);
    if m.evaluate_point(&p).is_ok() {
        p
    } else {
        home
    }
}

fn triple(v: &Value) -> [f64; 3] {
    let a = v.as_array().unwrap_or_else(|| panic!("not an array: {v}"));
    assert_eq!(a.len(), 3, "{v}");
    std::array::from_fn(|i| a[i].as_f64().unwrap())
}

/// `eval PRESET --json`: the design's mechanism and name, a workspace, no null or non-finite
/// number anywhere, the mechanism's reasons as the fail counts' keys, and every voxel counted
/// once.
#[test]
fn eval_of_the_preset() {
    for s in MECHANISMS {
        let name = s.presets[0];
        let v = json_of(&["eval", name, "--backend", "cpu", "--res", "32", "--json"]);
        assert_eq!(v["design"]["mechanism"], s.kind.key(), "{v}");
        assert_eq!(v["design"]["name"], name);
        assert!(v["volume"].as_f64().unwrap() > 0.0, "{name}: {v}");
        let mut bad = Vec::new();
        nulls(&v, "", &mut bad);
        assert!(
            bad.is_empty(),
            "{name}: null or non-finite values at {bad:?}"
        );
        let fails = v["fail_counts"].as_object().unwrap();
        let keys: Vec<&str> = fails.keys().map(String::as_str).collect();
        assert_eq!(keys, s.reasons, "{name}");
        let failed: u64 = fails.values().map(|x| x.as_u64().unwrap()).sum();
        assert_eq!(
            v["feasible_voxels"].as_u64().unwrap() + failed,
            v["total_voxels"].as_u64().unwrap(),
            "{name}"
        );
    }
}

/// `ik PRESET --p P --json` at a feasible point near home, then `fk` of its joint values, give
/// the point back as the working solution, with the 1/κ of the library.
#[test]
fn ik_and_fk_of_the_preset_round_trip() {
    for s in MECHANISMS {
        let name = s.presets[0];
        let m = Mechanism::new(&preset(name).unwrap());
        let p = off_home(&m);
        let at = format!("{},{},{}", p.x, p.y, p.z);
        let ik = json_of(&["ik", name, "--p", &at, "--json"]);
        assert_eq!(ik["feasible"], true, "{name}: {ik}");
        let k = ik["inverse_condition"].as_f64().unwrap();
        assert!(
            (k - m.evaluate_point(&p).unwrap()).abs() <= 1e-12,
            "{name}: 1/κ {k}"
        );
        let q = triple(&ik[s.joints.0]);
        let joints = format!("{},{},{}", q[0], q[1], q[2]);
        let fk = json_of(&["fk", name, s.joints.1, &joints, "--json"]);
        let back = triple(&fk["p"]);
        let tol = 1e-9 * size(&m.workspace_box().unwrap());
        for k in 0..3 {
            assert!((back[k] - p[k]).abs() <= tol, "{name}: {back:?} vs {p:?}");
        }
        let sols = fk["solutions"].as_array().unwrap();
        assert_eq!(sols.len(), 2, "{name}: {fk}");
        assert_eq!(triple(&sols[0]), back, "{name}");
    }
}

/// `render PRESET` writes the slices and the top view as pictures that decode, in reason colours
/// the mechanism's; `export PRESET` writes a PLY with one vertex per feasible voxel of `eval` at
/// the same resolution and a VTI whose feasible cells are those voxels, with mean 1/κ = GDI.
#[test]
fn render_and_export_the_preset() {
    for s in MECHANISMS {
        let name = s.presets[0];
        let dir = tempfile::tempdir().unwrap();
        let pics = dir.path().join("pics");
        run_ok(
            dexmap()
                .args(["render", name, "--backend", "cpu", "--px", "64"])
                .args(["--slices", "2", "--color", "reason", "--quiet", "--out"])
                .arg(&pics),
        );
        let colours: Vec<[u8; 3]> = (1..=s.reasons.len() as u8)
            .map(|code| dexmap::colormap::reason_color(s.kind, code))
            .collect();
        for picture in ["slices_z.png", "top.png"] {
            let img = image::open(pics.join(picture))
                .unwrap_or_else(|e| panic!("{name}: {picture}: {e}"))
                .to_rgb8();
            assert!(img.width() >= 64 && img.height() >= 64, "{name}: {picture}");
            if picture == "slices_z.png" {
                assert!(
                    img.pixels().any(|p| colours.contains(&p.0)),
                    "{name}: no reason colour in {picture}"
                );
            }
        }
        let metrics = json_of(&["eval", name, "--backend", "cpu", "--res", "24", "--json"]);
        let feasible = metrics["feasible_voxels"].as_u64().unwrap();
        assert!(
            feasible > 100,
            "{name}: {feasible} feasible voxels at res 24"
        );
        let export = |file: &str| {
            let path = dir.path().join(file);
            run_ok(
                dexmap()
                    .args(["export", name, "--backend", "cpu", "--res", "24", "--quiet"])
                    .arg("--out")
                    .arg(&path),
            );
            std::fs::read(&path).unwrap()
        };
        let (names, rows) = common::files::ply_vertices(&export("w.ply"));
        assert_eq!(rows.len() as u64, feasible, "{name}: PLY vertices");
        assert!(names.iter().any(|n| n == "inv_condition"), "{names:?}");
        let img = common::files::read_vti(&export("w.vti"));
        let array = |n: &str| &img.cell_arrays.iter().find(|a| a.0 == n).unwrap().1;
        let (inv, reason) = (array("inv_condition"), array("fail_reason"));
        let cells: Vec<usize> = (0..reason.len()).filter(|&i| reason[i] == 0.0).collect();
        assert_eq!(cells.len() as u64, feasible, "{name}: VTI feasible cells");
        let h = metrics["voxel_size"].as_f64().unwrap();
        assert!(
            img.spacing.iter().all(|&x| (x - h).abs() <= 1e-12 * h),
            "{name}"
        );
        let mean = cells.iter().map(|&i| inv[i]).sum::<f64>() / cells.len() as f64;
        let gdi = metrics["gdi"].as_f64().unwrap();
        assert!((mean - gdi).abs() < 1e-5, "{name}: {mean} vs GDI {gdi}");
    }
}

/// `bench PRESET --json` measures a positive throughput.
#[test]
fn bench_runs_the_preset() {
    for s in MECHANISMS {
        let name = s.presets[0];
        let v = json_of(&[
            "bench",
            name,
            "--backend",
            "cpu",
            "--res",
            "32",
            "--runs",
            "1",
            "--json",
        ]);
        assert!(
            v["voxels_per_second"].as_f64().unwrap() > 0.0,
            "{name}: {v}"
        );
        assert!(v["total_voxels"].as_u64().unwrap() > 0, "{name}: {v}");
        assert!(v["seconds"].as_f64().unwrap() > 0.0, "{name}: {v}");
    }
}

/// `--no-symmetry` gives the preset's V and GDI that the halves give.
#[test]
fn no_symmetry_gives_the_same_numbers_through_the_binary() {
    for s in MECHANISMS {
        let name = s.presets[0];
        let eval = |extra: &[&str]| {
            let mut args = vec!["eval", name, "--backend", "cpu", "--res", "48", "--json"];
            args.extend_from_slice(extra);
            let v = json_of(&args);
            (v["volume"].as_f64().unwrap(), v["gdi"].as_f64().unwrap())
        };
        let (v, g) = eval(&[]);
        let (v0, g0) = eval(&["--no-symmetry"]);
        assert_eq!(v, v0, "{name}");
        assert!((g - g0).abs() < 1e-12, "{name}: {g} vs {g0}");
    }
}
