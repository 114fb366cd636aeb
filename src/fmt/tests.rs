use super::*;

fn fmt(src: &str, style: OpStyle) -> String {
    match format_text("t.isl", src, &Options { style, width: 100 }) {
        Ok(s) => s,
        Err((_, d)) => panic!("{d:?}"),
    }
}

fn comments_of(s: &str) -> Vec<String> {
    comments::scan(s).into_iter().map(|c| c.text).collect()
}

#[test]
fn spacing_parentheses_and_blocks() {
    let src = "grid car { x: [-10,10] m/21; }\nset a=x<=(1+2)*3 m and not(b or c);\n";
    let out = fmt(src, OpStyle::Keep);
    assert_eq!(
        out,
        "grid car {\n    x: [-10, 10] m / 21;\n}\nset a = x <= (1 + 2) * (3 m) and not (b or c);\n"
    );
    assert_eq!(fmt(&out, OpStyle::Keep), out);
}

#[test]
fn units_next_to_powers_keep_their_meaning() {
    // `(2 m)^2` must not become `2 m^2` (the unit m^2).
    let out = fmt("const a = (2 m)^2 / (3 s);\nconst b = -x^2 - (-x)^2 - x^-2;\n", OpStyle::Keep);
    assert_eq!(out, "const a = (2 m)^2 / (3 s);\nconst b = -x^2 - (-x)^2 - x^(-2);\n");
}

#[test]
fn ascii_and_unicode_styles() {
    let src = "set f = ◇ a ∧ □[0 s, 1 s] ¬b ∨ (c U d) → x ≤ π;\nset g = always not a and y in [0, 1] m;\n";
    assert_eq!(fmt(src, OpStyle::Keep), src);
    assert_eq!(
        fmt(src, OpStyle::Ascii),
        "set f = eventually a and always[0 s, 1 s] not b or (c until d) implies x <= pi;\n\
         set g = always not a and y in [0, 1] m;\n"
    );
    assert_eq!(
        fmt(src, OpStyle::Unicode),
        "set f = ◇ a ∧ □[0 s, 1 s] ¬b ∨ (c U d) → x ≤ π;\nset g = □ ¬a ∧ y ∈ [0, 1] m;\n"
    );
}

#[test]
fn comments_are_kept_and_moved_out_of_expressions() {
    let src = "// head\n\n/* block\n   two */\nmodel m { // after brace\n  state x: m; // trailing\n\n  // before eq\n  x' = 1 /* inside */ + 2;\n  // last\n}\nset a = b // mid\n  and c;\n// end\n";
    let out = fmt(src, OpStyle::Keep);
    assert_eq!(comments_of(&out), comments_of(src), "{out}");
    assert_eq!(fmt(&out, OpStyle::Keep), out);
    assert!(out.contains("    state x: m;  // trailing\n"), "{out}");
    assert!(out.contains("    /* inside */\n    x' = 1 + 2;\n"), "{out}");
    assert!(out.starts_with("// head\n\n/* block\n   two */\nmodel m {  // after brace\n"), "{out}");
}

#[test]
fn long_formulas_break_at_the_loosest_operator() {
    let src = "vehicle V: m { spec eventually exit_number_two and always (east_arm_westbound or stem_southbound or crossing) and always not conflict(higher); }\n";
    let out = fmt(src, OpStyle::Keep);
    assert_eq!(
        out,
        "vehicle V: m {\n    spec eventually exit_number_two\n        and always (east_arm_westbound or stem_southbound or crossing)\n        and always not conflict(higher);\n}\n"
    );
    assert_eq!(fmt(&out, OpStyle::Keep), out);
}

#[test]
fn syntax_errors_refuse_to_format() {
    assert!(format_text("t.isl", "set a = b && c;", &Options::default()).is_err());
    assert!(format_text("t.isl", "set a = ;", &Options::default()).is_err());
}

#[test]
fn parameter_comments_stay_on_their_parameter() {
    let src = "model m(\n  a: length = 1 m, // the first\n  b: time = 2 s // the second\n) { state x: m; }\n\
               set s(d: angle, // a direction\n e: angle) = x <= 1 m;\n";
    let out = fmt(src, OpStyle::Keep);
    assert_eq!(
        out,
        "model m(\n    a: length = 1 m,  // the first\n    b: time = 2 s,  // the second\n) {\n    state x: m;\n}\n\
         set s(\n    d: angle,  // a direction\n    e: angle,\n) = x <= 1 m;\n"
    );
    assert_eq!(fmt(&out, OpStyle::Keep), out);
}
