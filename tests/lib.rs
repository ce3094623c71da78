//! Shared helpers of the tests that cross the crates (`tests/*.rs`; the Python ones are
//! in `tests/python/`, run by `scripts/test_python.sh`).

use std::path::{Path, PathBuf};

/// The repository's root.
pub fn repo_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the repository")
}

/// A file of `tests/data/`.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data")
        .join(name)
}
