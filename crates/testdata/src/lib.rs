//! Test-only loader for the external reference values in `tests/reference` (computed by
//! Pinocchio; see its README) and a tolerance check shared by every crate's tests.
//! Never write our own outputs into these files. Also the benchmark states ([`states`]) the
//! benches and `fgdyn bench` draw alike.

pub mod states;

use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The robots with reference cases.
pub const ROBOTS: [&str; 5] = ["planar_rr", "puma560_std", "ur5", "panda", "talos_reduced"];

/// `tests/reference` seen from the workspace root.
pub fn reference_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/reference")
}

/// `tests/reference/models/{name}.urdf`.
pub fn reference_urdf(name: &str) -> PathBuf {
    reference_dir().join("models").join(format!("{name}.urdf"))
}

/// The workspace's own `models/` folder.
pub fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

/// Hybrid-dynamics reference values of one case.
#[derive(Debug, Clone, Deserialize)]
pub struct Hybrid {
    /// Joints with known q̈.
    pub acc_known_idx: Vec<usize>,
    /// Joints with known τ.
    pub torque_known_idx: Vec<usize>,
    /// Complete q̈.
    pub a_full: Vec<f64>,
    /// Complete τ.
    pub tau_full: Vec<f64>,
}

/// One reference case.
#[derive(Debug, Clone, Deserialize)]
pub struct Case {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub v: Vec<f64>,
    /// Joint accelerations (input of RNEA).
    pub a: Vec<f64>,
    /// Torques (input of ABA).
    pub tau: Vec<f64>,
    /// RNEA(q, v, a).
    pub tau_rnea: Vec<f64>,
    /// ABA(q, v, tau).
    pub a_aba: Vec<f64>,
    /// Joint-space inertia.
    #[serde(rename = "M")]
    pub mass_matrix: Vec<Vec<f64>>,
    /// Bias forces.
    pub h: Vec<f64>,
    /// Gravity torques.
    pub g: Vec<f64>,
    /// Hybrid dynamics.
    pub hybrid: Hybrid,
    /// World pose (4x4) of every link frame.
    pub link_poses_world: BTreeMap<String, Vec<Vec<f64>>>,
}

/// A reference file.
#[derive(Debug, Clone, Deserialize)]
pub struct Reference {
    /// Model name.
    pub model: String,
    /// URDF path relative to the reference folder.
    pub urdf: String,
    /// Joint order of every vector.
    pub joint_names: Vec<String>,
    /// Gravity.
    pub gravity: [f64; 3],
    /// The cases.
    pub cases: Vec<Case>,
}

impl Reference {
    /// Loads `tests/reference/{name}.json`.
    pub fn load(name: &str) -> Reference {
        let path = reference_dir().join(format!("{name}.json"));
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }
    /// Absolute path of the URDF.
    pub fn urdf_path(&self) -> PathBuf {
        reference_dir().join(&self.urdf)
    }
}

/// Largest error of `got` against `expected`, counting each entry's error as
/// `min(abs, abs / |expected|)`-style: absolute for small values, relative for large ones
/// (|expected| > 10). Returns the worst absolute-or-relative error.
pub fn max_error(got: &[f64], expected: &[f64]) -> f64 {
    assert_eq!(got.len(), expected.len(), "length mismatch");
    got.iter()
        .zip(expected)
        .map(|(g, e)| {
            let abs = (g - e).abs();
            if e.abs() > 10.0 {
                abs / e.abs()
            } else {
                abs
            }
        })
        .fold(0.0, f64::max)
}

/// Asserts `max_error(got, expected) <= 1e-9` (absolute; relative 1e-10 would be stricter for
/// values above 10, so large values must agree to 1e-10 relative).
pub fn assert_close(what: &str, got: &[f64], expected: &[f64]) -> f64 {
    assert_eq!(got.len(), expected.len(), "{what}: length mismatch");
    let mut worst = 0.0f64;
    for (k, (g, e)) in got.iter().zip(expected).enumerate() {
        let abs = (g - e).abs();
        let ok = if e.abs() > 10.0 {
            abs / e.abs() <= 1e-10
        } else {
            abs <= 1e-9
        };
        assert!(ok, "{what}[{k}]: got {g}, expected {e} (error {abs:.3e})");
        worst = worst.max(if e.abs() > 10.0 { abs / e.abs() } else { abs });
    }
    worst
}

/// A global allocator that counts, per thread, the allocations (and reallocations) it makes,
/// for the no-allocation tests: declare it in the test binary with
/// `#[global_allocator] static GLOBAL: CountingAllocator = CountingAllocator;` and compare
/// [`thread_allocations`] before and after. Only the calling thread's allocations count, so the
/// test harness's own threads cannot disturb the test.
pub struct CountingAllocator;

thread_local! {
    /// Const-initialised and without destructor, so the allocator may touch it.
    static ALLOCATIONS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// Allocations made so far by the calling thread through [`CountingAllocator`].
pub fn thread_allocations() -> usize {
    ALLOCATIONS.with(std::cell::Cell::get)
}

/// Asserts that the calling thread's allocations are counted (the [`CountingAllocator`] is the
/// global allocator): the precondition of every no-allocation test, which would pass
/// vacuously without it.
pub fn assert_counting() {
    let probe = thread_allocations();
    drop(std::hint::black_box(vec![1u8; 32]));
    assert!(
        thread_allocations() > probe,
        "the counting allocator counts"
    );
}

// SAFETY: forwards to the system allocator; counting touches only a const thread-local.
unsafe impl std::alloc::GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: forwards the caller's GlobalAlloc contract unchanged to the system allocator.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: forwards the caller's GlobalAlloc contract unchanged to the system allocator.
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }
}

/// `tests/reference/{name}.json`, parsed (tests only: panics naming the file).
pub fn reference_json(name: &str) -> serde_json::Value {
    let path = reference_dir().join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: cannot read it: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The numbers of a JSON array (tests only: panics on anything else).
pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    (v.as_array().expect("a JSON array").iter())
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// One `#[test]` per reference robot, each calling `check("robot")`:
/// `fgdyn_testdata::per_robot_tests!(check: planar_rr, ur5);`.
#[macro_export]
macro_rules! per_robot_tests {
    ($check:ident: $($robot:ident),* $(,)?) => {
        $(
            #[test]
            fn $robot() {
                $check(stringify!($robot));
            }
        )*
    };
}
