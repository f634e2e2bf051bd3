//! Half the work by symmetry (`dexmap::symmetry`): designs that are not mirror symmetric are
//! evaluated whole. (That a symmetric design's halves give what every voxel gives, on both
//! backends and through the binary, is tested for every mechanism in tests/conformance.rs.)

use dexmap::cpu::reduce_with_symmetry;
use dexmap::design::Design;
use dexmap::evaluate::design_grid;
use dexmap::mechanism::Mechanism;

#[test]
fn a_twisted_3puu_is_evaluated_whole() {
    let d = Design::from_ratios("twisted", 3.0, 2.0, 4.0, 75.0, 10.0, 2.0, 20.0).unwrap();
    let m = Mechanism::new(&d);
    let grid = design_grid(&m, 32).unwrap();
    assert!(!dexmap::symmetry::mirrored(&m, &grid));
    assert_eq!(
        reduce_with_symmetry(&m, &grid, 0.0, true).0,
        reduce_with_symmetry(&m, &grid, 0.0, false).0
    );
}
