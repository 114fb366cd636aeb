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

    // ---- E04xx: runtime (owned by hj/) ----------------------------------------------------
    E0401 => "invalid grid (too few nodes on an axis, or empty bounds)",
    E0402 => "array shape or dimension does not match the grid",
    E0403 => "dynamics or input bounds are not finite on the grid",
    E0404 => "CFL condition: invalid CFL number or too many sub-steps",
    E0405 => "value function became non-finite",
    E0406 => "tube would exceed the memory limit",
    E0407 => "invalid time samples",
    E0408 => "invalid projection or inflation",

    // ---- E05xx: cache and results (owned by verify/) --------------------------------------

    // ---- W01xx/W02xx: front-end lints (owned by check/) ------------------------------------

    // ---- W03xx: TLT lints (owned by tlt/ and opt/) ----------------------------------------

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
