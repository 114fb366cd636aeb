//! Rendering of diagnostics. This is the only module that imports ariadne.
//!
//! TODO(front end): human rendering with ariadne (`IndexType::Byte`), `short`, `json`.
