//! Runtime errors on user mistakes point at the user's source (issue 15, item 2): a failure in
//! the solver carries the spans of the model equation, the grid, the part of the specification
//! being solved and the vehicle's model, not only a message. Each fixture in
//! `tests/fixtures/runtime/` passes `islc check` and fails in `islc verify`; the rendered
//! diagnostic is snapshotted.

use std::path::Path;
use std::process::Command;

fn verify(fixture: &str) -> (i32, String) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = tempfile::tempdir().expect("tempdir");
    let path = format!("tests/fixtures/runtime/{fixture}");
    let check = Command::new(env!("CARGO_BIN_EXE_islc"))
        .args(["check", &path])
        .current_dir(root)
        .env("NO_COLOR", "1")
        .output()
        .expect("islc runs");
    assert!(check.status.success(), "{fixture} passes check: {}", String::from_utf8_lossy(&check.stderr));
    let o = Command::new(env!("CARGO_BIN_EXE_islc"))
        .args(["verify", &path, "--no-cache", "--quiet", "--out"])
        .arg(out.path())
        .current_dir(root)
        .env("NO_COLOR", "1")
        .output()
        .expect("islc runs");
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn non_finite_dynamics_point_at_the_equation_and_the_vehicle() {
    let (code, err) = verify("nonfinite_dynamics.isl");
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("[E0403]"), "{err}");
    insta::assert_snapshot!(err);
}

#[test]
fn a_cfl_failure_points_at_the_grid_the_spec_and_the_model() {
    let (code, err) = verify("cfl.isl");
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("[E0404]"), "{err}");
    insta::assert_snapshot!(err);
}
