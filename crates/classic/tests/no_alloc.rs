//! The `*_into` functions allocate nothing once `Data` exists (Pinocchio's Model/Data split).

use fgdyn_classic::*;
use fgdyn_model::Robot;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;
thread_local! {
    /// Allocations made by this thread (the test's own; the harness's threads do not count).
    /// Const-initialised and without destructor, so the allocator may touch it.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        System.realloc(ptr, layout, new_size)
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn classical_algorithms_allocate_nothing_per_call() {
    let probe = ALLOCATIONS.with(Cell::get);
    drop(std::hint::black_box(vec![1u8; 32]));
    assert!(
        ALLOCATIONS.with(Cell::get) > probe,
        "the counting allocator counts"
    );
    let robot =
        Robot::from_urdf_file(fgdyn_testdata::reference_dir().join("models/talos_reduced.urdf"))
            .unwrap();
    let n = robot.dof();
    let mut data = Data::new(&robot);
    let g = Gravity::default();
    let (mut q, qd, qdd) = (vec![0.1; n], vec![0.2; n], vec![0.3; n]);
    let mut tau = vec![0.0; n];
    let mut out = vec![0.0; n];
    let known: Vec<Known> = (0..n)
        .map(|j| if j % 3 == 0 { Known::Qdd } else { Known::Tau })
        .collect();
    let (mut hq, mut ht) = (qdd.clone(), vec![1.0; n]);
    // warm up once
    rnea_into(&robot, &mut data, &q, &qd, &qdd, &g, None, &mut tau).unwrap();
    let before = ALLOCATIONS.with(Cell::get);
    for k in 0..1000 {
        q[k % n] += 1e-3;
        rnea_into(&robot, &mut data, &q, &qd, &qdd, &g, None, &mut tau).unwrap();
        aba_into(&robot, &mut data, &q, &qd, &tau, &g, None, &mut out).unwrap();
        crba_into(&robot, &mut data, &q).unwrap();
        forward_dynamics_crba_into(&robot, &mut data, &q, &qd, &tau, &g, None, &mut out).unwrap();
        hybrid_into(
            &robot, &mut data, &q, &qd, &known, &g, None, &mut hq, &mut ht,
        )
        .unwrap();
    }
    assert_eq!(ALLOCATIONS.with(Cell::get) - before, 0);
}
