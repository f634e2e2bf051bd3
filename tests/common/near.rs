//! The near test of the error estimates against testing every sub-point, for each mechanism: a
//! voxel the boundary cuts (its exact share differs from its centre's class) is flagged, and a
//! flagged voxel's share is the exact one.

use dexmap::kinematics::{
    feasible_link_dirs_after_first, feasible_link_dirs_near, leg_terms, NearTest, Puu3, Vec3,
    FAR_FAILURE,
};
use dexmap::mechanism::rotary_delta::{self, DeltaNear, RotaryDelta};
use dexmap::mechanism::Mechanism;

/// What the near test and the kernel's share make of one voxel, beside testing its eight
/// sub-points.
#[derive(Debug, Clone, Copy)]
pub struct Verdict {
    /// The voxel's centre.
    pub p: Vec3,
    /// The centre's class with the near test is the one without it.
    pub unchanged: bool,
    pub feasible: bool,
    /// The test flagged a constraint near the voxel (and no failure beyond its reach).
    pub flagged: bool,
    /// The voxel costs sub-point tests (the rotary delta's failures beyond reach do not).
    pub tested: bool,
    /// The share the kernel takes: from the flagged constraints where flagged, else the class.
    pub share: f64,
    /// The share of its eight sub-points that are feasible, each tested.
    pub exact: f64,
}

impl Verdict {
    /// The boundary cuts the voxel: its exact share is not its centre's class.
    pub fn cut(&self) -> bool {
        self.exact != f64::from(u8::from(self.feasible))
    }
}

/// The 3-PUU's verdict at `p` with the near test `t` (of voxel edge `t.h`).
pub fn puu3(m: &Puu3, t: &NearTest, p: &Vec3) -> Verdict {
    let (leg, along, disc) = leg_terms(m, &m.limbs[0], p);
    let first = (leg, along, disc, disc.max(0.0).sqrt());
    let mut near = 0;
    let centre = feasible_link_dirs_near::<true>(m, p, first, t, &mut near);
    let plain = feasible_link_dirs_after_first(m, p, first);
    let feasible = centre.is_ok();
    let flagged = near != 0 && near & FAR_FAILURE == 0;
    Verdict {
        p: *p,
        unchanged: feasible == plain.is_ok(),
        feasible,
        flagged,
        tested: flagged,
        share: if flagged {
            dexmap::subvoxel::sub_voxel_fraction(m, p, t, near, feasible, false)
        } else {
            f64::from(u8::from(feasible))
        },
        exact: dexmap::subvoxel::sub_voxel_fraction_exact(m, p, t.h),
    }
}

/// The rotary delta's verdict at `p` with the near test `t` (of voxel edge `t.h`).
pub fn rotary_delta(m: &RotaryDelta, t: &DeltaNear, p: &Vec3) -> Verdict {
    let mut near = 0;
    let feasible = rotary_delta::feasible_forearms_near::<true>(m, p, t, &mut near).is_ok();
    let flagged = near != 0 && near & FAR_FAILURE == 0;
    Verdict {
        p: *p,
        unchanged: feasible == rotary_delta::evaluate_point(m, p).is_ok(),
        feasible,
        flagged,
        tested: flagged && (feasible || !rotary_delta::violated_beyond_reach(m, p, t)),
        share: if flagged {
            rotary_delta::sub_voxel_fraction(m, p, t, near, feasible, false)
        } else {
            f64::from(u8::from(feasible))
        },
        exact: dexmap::subvoxel::sub_voxel_fraction_exact_by(p, t.h, |q| {
            rotary_delta::evaluate_point(m, q).is_ok()
        }),
    }
}

/// The verdicts at `points` of a mechanism's near test for voxels of edge `h`.
pub fn verdicts(m: &Mechanism, h: f64, points: &[Vec3]) -> Vec<Verdict> {
    match m {
        Mechanism::Puu3(m) => {
            let t = NearTest::new(m, h);
            points.iter().map(|p| puu3(m, &t, p)).collect()
        }
        Mechanism::RotaryDelta(m) => {
            let t = DeltaNear::new(m, h);
            points.iter().map(|p| rotary_delta(m, &t, p)).collect()
        }
    }
}

/// Counts over the voxels judged.
#[derive(Debug, Default, Clone, Copy)]
pub struct Tally {
    pub judged: usize,
    pub cut: usize,
    pub flagged: usize,
    pub tested: usize,
    /// Flagged voxels whose share is not the exact one.
    pub misjudged: usize,
}

impl Tally {
    /// Judges one voxel: the near test never changes its class, never misses a voxel the
    /// boundary cuts, and (unless `approximate`, where the share of a flagged voxel may be
    /// misjudged and is counted) takes the exact share of a flagged one.
    #[track_caller]
    pub fn judge(&mut self, v: &Verdict, approximate: bool, what: &str) {
        assert!(
            v.unchanged,
            "{what}: the near test changed the result at {:?}",
            v.p
        );
        self.judged += 1;
        if v.cut() {
            self.cut += 1;
            assert!(
                v.flagged,
                "{what}: voxel at {:?} is cut (share {}) but not flagged",
                v.p, v.exact
            );
        }
        if v.flagged {
            self.flagged += 1;
            self.tested += usize::from(v.tested);
            if v.share != v.exact {
                assert!(
                    approximate,
                    "{what}: {:?}: share {}, every sub-point {}",
                    v.p, v.share, v.exact
                );
                self.misjudged += 1;
            }
        }
    }
}
