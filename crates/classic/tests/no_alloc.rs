//! The `*_into` functions allocate nothing once `Data` exists (Pinocchio's Model/Data split).

use fgdyn_classic::*;
use fgdyn_model::Robot;
use fgdyn_testdata::{assert_counting, thread_allocations, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn classical_algorithms_allocate_nothing_per_call() {
    assert_counting();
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
    let before = thread_allocations();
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
    assert_eq!(thread_allocations() - before, 0);
}

#[test]
fn free_flyer_algorithms_allocate_nothing_per_call() {
    let robot = Robot::from_urdf_file(fgdyn_testdata::reference_dir().join("models/solo12.urdf"))
        .unwrap()
        .with_floating_base();
    let (n, nv) = (robot.dof(), robot.nv());
    let mut data = Data::new(&robot);
    let g = Gravity::default();
    let mut q = vec![0.1; robot.nq()];
    q[3..7].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
    let (qd, qdd) = (vec![0.2; nv], vec![0.3; nv]);
    let (mut tau, mut out) = (vec![0.0; nv], vec![0.0; nv]);
    let known: Vec<Known> = (0..=n)
        .map(|j| if j % 3 == 1 { Known::Qdd } else { Known::Tau })
        .collect();
    let (mut hq, mut ht) = (qdd.clone(), vec![1.0; nv]);
    rnea_ff_into(&robot, &mut data, &q, &qd, &qdd, &g, None, &mut tau).unwrap();
    let before = thread_allocations();
    for k in 0..1000 {
        q[7 + k % n] += 1e-3;
        rnea_ff_into(&robot, &mut data, &q, &qd, &qdd, &g, None, &mut tau).unwrap();
        aba_ff_into(&robot, &mut data, &q, &qd, &tau, &g, None, &mut out).unwrap();
        hybrid_ff_into(
            &robot, &mut data, &q, &qd, &known, &g, None, &mut hq, &mut ht,
        )
        .unwrap();
    }
    assert_eq!(thread_allocations() - before, 0);
}
