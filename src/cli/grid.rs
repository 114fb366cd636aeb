//! `--grid` and `--grid-scale`: the override is the library's ([`crate::driver::grid`]).

pub use crate::driver::grid::GridOverride;
