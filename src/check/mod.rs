//! Stage 2: names, types, units, models -> typed HIR. (Front end owns this module.)

pub mod hir;
