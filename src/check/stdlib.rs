//! The standard library, embedded in the binary. `use std::models::bicycle5d;` loads
//! `stdlib/models/bicycle5d.isl`, registered in the source map as `<stdlib/models/bicycle5d.isl>`.

/// `(module path below std::, source text)`.
pub const MODULES: &[(&str, &str)] = &[
    ("models/bicycle5d.isl", include_str!("../../stdlib/models/bicycle5d.isl")),
    ("models/dubins3d.isl", include_str!("../../stdlib/models/dubins3d.isl")),
    ("models/double_integrator.isl", include_str!("../../stdlib/models/double_integrator.isl")),
    ("models/single_integrator.isl", include_str!("../../stdlib/models/single_integrator.isl")),
];

/// The stdlib file of a `use std::a::b;` path (`["a", "b"]`), if it exists.
pub fn lookup(path: &[&str]) -> Option<(&'static str, &'static str)> {
    let file = format!("{}.isl", path.join("/"));
    MODULES.iter().find(|(p, _)| *p == file).copied()
}

/// The name a stdlib module is shown under in diagnostics.
pub fn display_name(file: &str) -> String {
    format!("<stdlib/{file}>")
}

/// `std::models::bicycle5d` for each module, for did-you-mean.
pub fn module_paths() -> Vec<String> {
    MODULES.iter().map(|(p, _)| format!("std::{}", p.trim_end_matches(".isl").replace('/', "::"))).collect()
}
