//! The error-code registry: every diagnostic islc emits has exactly one of these codes.
//!
//! Codes are stable forever: they appear in snapshots, in CI logs and in users' search
//! engines. Ranges: `E01xx` syntax, `E02xx` names, types, units and models, `E03xx` lowering
//! and TLT well-formedness, `E04xx` runtime (grid, CFL, non-finite values, memory), `E05xx`
//! cache and results, `W0xxx` warnings (lints). Add a code in its own section, with a one-line
//! title; the README's table of codes is checked against this list by a test.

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

            /// One-line title of the code (the README's table lists these).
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

    // ---- E02xx: names, types, units, models (owned by check/) -----------------------------

    // ---- E03xx: lowering and TLT (owned by tlt/ and opt/) ---------------------------------
    E0301 => "`not` applied to `until` cannot be computed with reach-avoid tubes",
    E0302 => "time window of a temporal operator lies outside the horizon",
    E0303 => "bounded temporal operator nested inside another temporal operator",

    // ---- E04xx: runtime (owned by hj/) ----------------------------------------------------

    // ---- E05xx: cache and results (owned by verify/) --------------------------------------
    E0501 => "the offline-tube cache cannot be opened, read or written",
    E0502 => "the results directory cannot be written",
    E0503 => "a results directory cannot be read (missing or malformed report, manifest or tube)",
    E0504 => "a figure cannot be rendered or written",
    // Warnings of verify/ (cache and results) use W05xx, so they never collide with hj's W04xx.
    W0501 => "corrupt offline-tube cache entry ignored and recomputed",
    W0502 => "the offline-tube cache is unavailable; continuing without it",

    // ---- W01xx/W02xx: front-end lints (owned by check/) ------------------------------------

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
