//! The Python interpreter that runs a bench's reference implementation: the one named by
//! the bench's environment variable, else the venv `scripts/bench` sets up with the pinned
//! references (`<workspace>/.venv-bench`), so that `cargo bench` alone measures them too
//! once that script has run. `None`: the bench reports the reference as not measured.

use std::path::PathBuf;

/// `$var`, else `<workspace>/.venv-bench/bin/python` if it exists.
pub fn reference_python(var: &str) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(var) {
        return Some(PathBuf::from(p));
    }
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.venv-bench/bin/python");
    venv.is_file().then_some(venv)
}
