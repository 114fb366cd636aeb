//! Process exit codes of every `islc` command, defined once.
//!
//! | code | meaning |
//! |------|---------|
//! | 0 | success (`verify`: every vehicle is feasible) |
//! | 1 | errors in the input, or a failure while running (diagnostics say which) |
//! | 2 | usage error, or a file or directory that cannot be read or written |
//! | 3 | `verify`: the run completed and some vehicle is infeasible |

/// Success; for `islc verify`, every vehicle's specification is feasible.
pub const OK: i32 = 0;
/// Errors in the input, or a failure while running (numerics, cache, results); `verify`
/// writes no report then.
pub const ERRORS: i32 = 1;
/// A usage error, or a file or directory that cannot be read or written.
pub const USAGE: i32 = 2;
/// `islc verify`: the run completed and at least one vehicle's specification is infeasible.
pub const INFEASIBLE: i32 = 3;
