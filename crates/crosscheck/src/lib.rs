//! Test-only crate: `tests/` checks graph dynamics (`fgdyn-dynamics`) against the classical
//! algorithms (`fgdyn-classic`) on random trees. It exists so that neither of the two crates
//! has to depend on the other, not even for tests.
