//! `dexmap::CANCEL`, the flag a program embedding the library (the Python package, on Ctrl-C)
//! sets to stop an evaluation in flight. Its own test binary: the flag is process-wide, and
//! would spoil any test running beside it.

use dexmap::backend::Backend;
use dexmap::design::preset;
use dexmap::mechanism::Mechanism;
use dexmap::regions::RegionSpec;
use std::sync::atomic::Ordering;

#[test]
fn cancel_flag_stops_the_cpu_evaluator_and_clearing_it_restores_the_numbers() {
    let design = preset("paper-max-volume").unwrap();
    let m = Mechanism::new(&design);
    let grid = dexmap::evaluate::design_grid(&m, 64).unwrap();
    let spec = RegionSpec::default();
    let before = Backend::Cpu.reduce(&[(&m, grid)], &spec).unwrap()[0].0;
    assert!(before.feasible > 0);

    dexmap::CANCEL.store(true, Ordering::SeqCst);
    let start = std::time::Instant::now();
    let cancelled = Backend::Cpu.reduce(&[(&m, grid)], &spec).unwrap()[0].0;
    let field = dexmap::cpu::field(&m, &dexmap::workspace::SampleGrid::from_voxels(&grid));
    let took = start.elapsed();
    dexmap::CANCEL.store(false, Ordering::SeqCst);
    // Every row skipped: nothing counted, and fast.
    assert_eq!(cancelled.feasible, 0);
    assert!(field.reason.iter().all(|&r| r == 0) && field.inv_cond.iter().all(|&v| v == 0.0));
    assert_eq!(field.reason.len() as u64, grid.total());
    assert!(took.as_secs_f64() < 0.5, "took {took:?}");

    let after = Backend::Cpu.reduce(&[(&m, grid)], &spec).unwrap()[0].0;
    assert_eq!(after.feasible, before.feasible);
    assert_eq!(after.sum_inv_cond.to_bits(), before.sum_inv_cond.to_bits());
}
