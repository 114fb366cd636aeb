//! Where the cursor is, for completion: which declaration it is inside, found by a lexical scan
//! of the text before it (comments skipped, brackets counted). It needs no parse, so it works on
//! the half-typed text an editor asks about while the user types.

/// The declaration around the cursor.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Context {
    /// Between declarations: a declaration keyword comes next.
    TopLevel,
    /// Inside `model NAME ... { ... }`.
    Model(Option<String>),
    /// Inside `set NAME(...) = ...;`.
    Set(Option<String>),
    /// Inside `vehicle NAME: MODEL(...) { ... }` (`None` until the model is written).
    Vehicle(Option<String>),
    /// Inside `grid MODEL { ... }`.
    Grid(Option<String>),
    /// Inside `priority A > B > ...;`.
    Priority,
    /// Inside another declaration whose body is an expression (`const`, `clearance`, `horizon`).
    Expr,
    /// Inside `use ...;`.
    Use,
}

/// Declaration keywords: what may start a top-level item.
pub const TOP_KEYWORDS: &[&str] = crate::syntax::DECLARATION_KEYWORDS;

struct Stmt {
    keyword: String,
    /// The identifiers after the keyword, at bracket depth 0, in order.
    names: Vec<String>,
    /// The identifier after a `:` at depth 0 (a vehicle's model).
    after_colon: Option<String>,
    colon: bool,
}

/// The context at byte `offset` of `text` (clamped to the text, and to a char boundary).
pub fn context_at(text: &str, offset: usize) -> Context {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let s = &text[..end];
    let b = s.as_bytes();
    let mut depth = 0i32;
    let mut stmt: Option<Stmt> = None;
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if c == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i < b.len() && !(b[i] == b'*' && b.get(i + 1) == Some(&b'/')) {
                i += 1;
            }
            i += 2;
            continue;
        }
        if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            let word = &s[start..i];
            // A word that reaches the cursor is the one being completed, not a finished name.
            let at_cursor = i == b.len();
            match &mut stmt {
                None if depth == 0 => {
                    if at_cursor {
                        return Context::TopLevel;
                    }
                    stmt = Some(Stmt {
                        keyword: word.to_string(),
                        names: vec![],
                        after_colon: None,
                        colon: false,
                    });
                }
                Some(st) if depth == 0 && !at_cursor => {
                    if st.colon && st.after_colon.is_none() {
                        st.after_colon = Some(word.to_string());
                    } else {
                        st.names.push(word.to_string());
                    }
                }
                _ => {}
            }
            continue;
        }
        match c {
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' => depth = (depth - 1).max(0),
            b'}' => {
                depth = (depth - 1).max(0);
                if depth == 0
                    && stmt
                        .as_ref()
                        .is_some_and(|st| matches!(st.keyword.as_str(), "model" | "vehicle" | "grid"))
                {
                    stmt = None;
                }
            }
            b';' if depth == 0 => stmt = None,
            b':' if depth == 0 => {
                if let Some(st) = &mut stmt {
                    st.colon = true;
                }
            }
            _ => {}
        }
        i += 1;
    }
    let Some(st) = stmt else { return Context::TopLevel };
    let first = st.names.first().cloned();
    match st.keyword.as_str() {
        "model" => Context::Model(first),
        "set" => Context::Set(first),
        "vehicle" => Context::Vehicle(st.after_colon),
        "grid" => Context::Grid(first),
        "priority" => Context::Priority,
        "use" => Context::Use,
        _ => Context::Expr,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(text: &str) -> Context {
        let k = text.find('|').expect("cursor");
        context_at(&text.replace('|', ""), k)
    }

    #[test]
    fn declarations_are_found_without_a_parse() {
        assert_eq!(at("|"), Context::TopLevel);
        assert_eq!(at("set a = x <= 1 m;\nve|"), Context::TopLevel);
        assert_eq!(at("set a = x <= 1 m;\nset b = a and |"), Context::Set(Some("b".into())));
        assert_eq!(at("set heading(dir: angle) = theta in [dir - |"), Context::Set(Some("heading".into())));
        assert_eq!(
            at("vehicle V1: bicycle5d(wheelbase = 0.32 m) {\n  spec eventually ex|"),
            Context::Vehicle(Some("bicycle5d".into()))
        );
        assert_eq!(at("vehicle V1: bic|"), Context::Vehicle(None), "the model is being typed");
        assert_eq!(at("vehicle V1: m { spec true; }\n|"), Context::TopLevel, "closed by its brace");
        assert_eq!(
            at("model m(k: length = 1 m) {\n state x: length;\n x' = |"),
            Context::Model(Some("m".into()))
        );
        assert_eq!(at("grid bicycle5d {\n  x in [-1.2, 1.2|"), Context::Grid(Some("bicycle5d".into())));
        assert_eq!(at("priority V1 > |"), Context::Priority);
        assert_eq!(at("clearance 0.1 m;\nconst c = |"), Context::Expr);
        assert_eq!(at("use std::|"), Context::Use);
    }

    #[test]
    fn comments_and_unicode_do_not_confuse_the_scan() {
        assert_eq!(at("// vehicle V: m {\n|"), Context::TopLevel);
        assert_eq!(at("/* set a = b; { */ set s = x ∈ [0, 1] m ∧ |"), Context::Set(Some("s".into())));
        // An offset inside a multi-byte character is moved back to its start.
        let t = "set a = x ∈ [0, 1];";
        let k = t.find('∈').expect("char") + 1;
        assert_eq!(context_at(t, k), Context::Set(Some("a".into())));
        assert_eq!(context_at(t, 10_000), Context::TopLevel, "past the end: after the `;`");
    }
}
