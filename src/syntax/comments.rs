//! Comments are silent in the grammar, so the formatter (and `check`, for comments that
//! carry meaning) find them with a small scan of the source text (outside string literals); the
//! formatter re-attaches each one by byte position.

/// One `// line` or `/* block */` comment.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Comment {
    pub start: usize,
    pub end: usize,
    /// The comment text, trailing whitespace trimmed.
    pub text: String,
}

/// Every comment of `src`, in order. The scan follows the grammar: `//` runs to the end of the
/// line, `/*` to the first `*/` (no nesting), and string literals (`"..."`, which cannot span
/// lines) are skipped. An unterminated block comment runs to the end of the text (the parser
/// reports it; the formatter refuses such files before this matters).
pub fn scan(src: &str) -> Vec<Comment> {
    let b = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' && b[i] != b'\n' {
                    i += 1;
                }
                i += 1;
            }
            b'/' if b.get(i + 1) == Some(&b'/') => {
                let end = src[i..].find('\n').map_or(src.len(), |k| i + k);
                out.push(Comment { start: i, end, text: src[i..end].trim_end().to_string() });
                i = end;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                let end = src[i + 2..].find("*/").map_or(src.len(), |k| i + 2 + k + 2);
                out.push(Comment { start: i, end, text: src[i..end].trim_end().to_string() });
                i = end;
            }
            _ => i += 1,
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::scan;

    #[test]
    fn finds_line_and_block_comments_but_not_in_strings() {
        let src = "use \"a//b.isl\"; // one\n/* two\n lines */ set a = b; /**/";
        let c = scan(src);
        let texts: Vec<_> = c.iter().map(|c| c.text.as_str()).collect();
        assert_eq!(texts, ["// one", "/* two\n lines */", "/**/"]);
        assert_eq!(&src[c[1].start..c[1].end], "/* two\n lines */");
    }

    #[test]
    fn unicode_before_a_comment_keeps_byte_offsets() {
        let src = "set f = □ a; // ◇ note  \n";
        let c = scan(src);
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].text, "// ◇ note");
        assert_eq!(&src[c[0].start..c[0].start + 2], "//");
    }
}
