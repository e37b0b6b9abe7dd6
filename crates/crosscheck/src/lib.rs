//! Test-only crate: `tests/` checks graph dynamics (`fgdyn-dynamics`) against the classical
//! algorithms (`fgdyn-classic`) on random trees. It exists so that neither of the two crates
//! has to depend on the other, not even for tests.
//!
//! `tests/module_cycles.rs` reads the sources of every crate of the workspace: no import cycle
//! between the top-level modules of any crate (ARCHITECTURE.md, invariants).
