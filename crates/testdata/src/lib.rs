//! Tests' access to the project's reference data, kept beside the repository in
//! `../shared/data` (CI puts it there; a user's fresh clone may not have it). One place for
//! the rule every test follows: absent data is SKIPPED on a user's machine and a failure in CI
//! (`GAIT_REQUIRE_ALL` set, as `.ci/run` does), so a missing install cannot pass for green.
use std::path::PathBuf;

/// The folder that holds the reference data (`../shared/data` beside the repository).
pub fn shared_data_root() -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

/// A file or folder of the reference data (`path` relative to `shared/data`); `None`, and a
/// SKIPPED line, when it is absent.
pub fn shared_data(path: &str) -> Option<PathBuf> {
    let full = shared_data_root().join(path);
    if !full.exists() {
        skipped(&format!(
            "{} is absent (reference data of the project)",
            full.display()
        ));
        return None;
    }
    Some(full)
}

/// A test part that cannot run here (its data, Python or tools are missing): on a user's
/// machine it says SKIPPED; in CI it fails.
pub fn skipped(what: &str) {
    assert!(
        std::env::var_os("GAIT_REQUIRE_ALL").is_none(),
        "GAIT_REQUIRE_ALL is set but this test cannot run: {what}"
    );
    eprintln!("SKIPPED {what}");
}
