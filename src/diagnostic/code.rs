//! The error-code registry: every diagnostic islc emits has exactly one of these codes.
//!
//! Codes are stable forever: they appear in snapshots, in CI logs and in users' search
//! engines. Ranges: `E01xx` syntax, `E02xx` names, types, units and models, `E03xx` lowering
//! and TLT well-formedness, `E04xx` runtime (grid, CFL, non-finite values, memory), `E05xx`
//! cache and results, `W0xxx` warnings (lints). Add a code in its own section, with a one-line
//! title; the guide's table of codes (`docs/src/errors.md`) is generated from this list by
//! `tests/docs.rs`, which fails while it differs; `ISLC_BLESS=1 cargo test --locked --test docs
//! the_error_table_is_the_registry` rewrites it (`docs/src/development.md`).

macro_rules! codes {
    ($($code:ident => $title:literal,)*) => {
        /// A stable diagnostic code such as `E0203`.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Code {
            $(#[doc = $title] $code,)*
        }

        impl Code {
            /// Every code, in declaration order.
            pub const ALL: &'static [Code] = &[$(Code::$code,)*];

            /// The code as written in diagnostics, e.g. `"E0203"`.
            pub fn as_str(self) -> &'static str {
                match self { $(Code::$code => stringify!($code),)* }
            }

            /// One-line title of the code (the guide's table of codes lists these).
            pub fn title(self) -> &'static str {
                match self { $(Code::$code => $title,)* }
            }
        }
    };
}

codes! {
    // ---- internal -------------------------------------------------------------------------
    E0001 => "internal compiler error (a bug in islc)",

    // ---- E01xx: syntax (owned by syntax/) --------------------------------------------------
    E0101 => "syntax error",
    E0102 => "missing `;`",
    E0103 => "unknown unit",
    E0104 => "C-style operator (`&&`, `||`, `!`, `->`) instead of `and`, `or`, `not`, `implies`",
    E0105 => "unterminated block comment",
    E0106 => "input too deeply nested or too long",
    E0107 => "LTL's `F` or `G` written for `eventually` or `always`",

    // ---- E02xx: names, types, units, models (owned by check/) -----------------------------
    E0201 => "unknown name",
    E0202 => "name defined twice",
    E0203 => "dimension mismatch",
    E0204 => "wrong kind of name (a set where a number is expected, a model where a set is, ...)",
    E0205 => "dynamics not affine in inputs and disturbances",
    E0206 => "state without exactly one dynamics equation",
    E0207 => "wrong arguments (count, names, missing values)",
    E0208 => "set mixes state variables of two models, or is used with the wrong model",
    E0209 => "invalid grid (count, bounds, missing or extra axis)",
    E0210 => "periodicity mismatch between a state and its grid axis",
    E0211 => "invalid horizon or sampling step",
    E0212 => "bounds out of order or empty interval",
    E0213 => "polygon not convex or degenerate",
    E0214 => "priority order does not name every vehicle exactly once",
    E0215 => "`conflict` refers to a vehicle that is not of higher priority",
    E0216 => "vehicle without exactly one entry, exit and spec",
    E0217 => "temporal formula outside the fragment the backend computes",
    E0218 => "`conflict` outside `always not conflict(...)`",
    E0219 => "set expression not of a supported shape (not linear in the state, bad tuple)",
    E0220 => "missing declaration (grid of a model, horizon)",
    E0221 => "time bound or window outside the horizon",
    E0222 => "module not found",
    E0223 => "cyclic definition",
    E0224 => "value not a constant or out of range",
    E0225 => "item not allowed here (e.g. a vehicle in an imported module)",
    E0226 => "model dynamics not finite with these parameters (a division by zero)",
    E0227 => "a state bounded only by the grid (no model limit or `always` rule keeps it inside)",
    E0228 => "a vehicle that lower vehicles avoid has a goal that is not its exit",
    E0229 => "a vehicle's entry or exit lies outside its model's grid",

    // ---- E03xx: lowering and TLT (owned by tlt/ and opt/) ---------------------------------
    // E0301–E0303 are retired (never reused): the checker owns the LTL fragment (E0217 for
    // negated or nested temporal operators, E0221 for windows outside the horizon); lowering
    // meets such formulas only in an unchecked HIR and reports an internal error (E0001).
    E0304 => "bounded `until` whose window starts after 0 cannot be computed exactly",

    // ---- E04xx: runtime (owned by hj/) ----------------------------------------------------
    E0401 => "invalid grid (too few nodes on an axis, or empty bounds)",
    E0402 => "array shape or dimension does not match the grid",
    E0403 => "dynamics or input bounds are not finite on the grid",
    E0404 => "CFL condition: invalid CFL number or too many sub-steps",
    E0405 => "value function became non-finite",
    E0406 => "tube would exceed the memory limit",
    E0407 => "invalid time samples",
    E0408 => "invalid projection or inflation",
    E0409 => "the run was interrupted (Ctrl-C in an embedding such as Python)",

    // ---- E05xx: cache and results (owned by verify/) --------------------------------------
    E0501 => "the tube cache cannot be opened, read or written",
    E0502 => "the results directory cannot be written",
    E0503 => "a results directory cannot be read (missing or malformed report, manifest or tube)",
    E0504 => "a figure cannot be rendered or written",
    E0505 => "the plan uses a construct the executor cannot run",
    // Warnings of verify/ (cache and results) use W05xx, so they never collide with hj's W04xx.
    W0501 => "corrupt tube cache entry ignored and recomputed",
    W0502 => "the tube cache is unavailable; continuing without it",
    W0503 => "a vehicle has no arrival window: it is infeasible and not admitted",
    W0504 => "a verdict does not hold on a finer grid (`--refine`)",
    W0505 => "`--refine` was skipped (the finer grid does not fit, or its run failed)",
    W0506 => "the accuracy was raised to `high`: a corridor that lower vehicles avoid is never solved coarser",
    W0507 => "the remote tube cache is unreachable, slow or refused a request: tubes are computed, and uploaded when it returns",
    W0508 => "a damaged remote tube cache entry was deleted and its tube recomputed",

    // ---- E06xx: control queries and closed-loop simulation (owned by control/, sim/) --------
    E0601 => "unknown vehicle in a results directory",
    E0602 => "the scenario of a results directory cannot be re-checked or does not match it",
    E0603 => "bad `--state`: unknown, repeated or missing state, or not a number",
    E0604 => "state or time outside the grid or the horizon",
    E0605 => "bad `--time` value",
    E0606 => "specification outside the fragment `islc simulate` checks",
    E0607 => "a results directory has no corridor tube for a vehicle (`islc simulate --joint` needs one)",

    // ---- E07xx: reading input files (owned by fsread and cli/) ---------------------------------
    E0701 => "source file cannot be read (missing, not a regular file, too large or not UTF-8)",

    // ---- E08xx: the intersection manager (owned by serve/ and cli/serve.rs) ------------------
    E0801 => "the file cannot be served (no vehicle, or vehicles on different grids)",
    E0802 => "the manager's database cannot be used (held by another manager, read-only, damaged, or for another scenario)",
    E0803 => "the manager's token is missing where it is required (a `--listen` beyond loopback), cannot be read, or is too weak",

    // ---- E09xx/W09xx: importers (owned by import/ and cli/import.rs) ------------------------
    E0901 => "the file to import is not well-formed XML or not a CommonRoad scenario",
    E0902 => "unsupported CommonRoad format version",
    E0903 => "a CommonRoad element is missing, malformed or has a duplicate id",
    E0904 => "a CommonRoad reference names an id the file does not define",
    E0905 => "the requested intersection does not exist or has no route",
    E0906 => "the imported file does not check (a bug in the importer)",
    W0901 => "a CommonRoad element is not mapped into the imported file",
    W0902 => "right-before-left is cyclic: the priority order breaks the cycle",
    W0903 => "lanelet pieces with no area were dropped",

    // ---- W01xx/W02xx: front-end lints (owned by check/) ------------------------------------
    W0101 => "set is empty",
    W0102 => "set narrower than one grid cell",
    W0103 => "goal not reachable by any road region",
    W0104 => "goal outside the grid",
    W0105 => "memory estimate of the solve over the limit",
    W0106 => "grid spacing above the clearance: resolution sets the safety distance",
    W0107 => "set narrower than two grid cells",
    W0108 => "vehicle moves more than a grid cell between samples",
    W0109 => "no state of an entry set obeys the vehicle's always rules",
    W0110 => "an angle beyond a full turn written without a unit (radians; degrees meant?)",
    W0201 => "set declared but never used",
    W0202 => "constant declared but never used",

    // ---- W03xx: TLT lints (owned by tlt/ and opt/) ----------------------------------------
    W0301 => "satisfaction set is over-approximated: a feasible verdict would be unsound",
    W0302 => "satisfaction set has no approximation guarantee (mix of under and over)",
    W0303 => "specification folds to the empty set: the vehicle can never satisfy it",

    // ---- W04xx: runtime warnings (owned by hj/ and verify/) -------------------------------
}

impl std::fmt::Display for Code {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique_and_well_formed() {
        let mut seen = std::collections::BTreeSet::new();
        for c in Code::ALL {
            let s = c.as_str();
            assert!(seen.insert(s), "duplicate code {s}");
            assert_eq!(s.len(), 5, "{s}");
            assert!(s.starts_with('E') || s.starts_with('W'), "{s}");
            assert!(s[1..].chars().all(|c| c.is_ascii_digit()), "{s}");
        }
    }
}
