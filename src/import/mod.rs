//! Importers: other formats to `.isl` text (`islc import ...`).
//!
//! An importer reads a foreign file into its own data model, reports what it cannot read as
//! E09xx diagnostics labelled in the foreign file, and writes `.isl` text that the caller
//! formats and checks. What it cannot map into the language is a W09xx warning and a comment
//! in the output, never dropped silently.

pub mod commonroad;
