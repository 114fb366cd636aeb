//! Sources and byte spans.
//!
//! Every AST node and every diagnostic label points into a [`SourceMap`] through a [`Span`]:
//! a byte range (pest gives byte offsets; we keep them, never char offsets) in one [`SourceId`].
//! User files are registered by the CLI or by tests; stdlib modules are registered under
//! pseudo-paths such as `<stdlib/models/bicycle5d.isl>`. The library itself does no file I/O.

use serde::{Deserialize, Serialize};

/// Read a source file for any command (check, fmt, tlt, verify, the results of a run): only a
/// regular file within the size limit ([`crate::fsread`]). `Err` is a user-facing message
/// (missing file, directory, FIFO or device, over the size limit, not UTF-8), printed as
/// `islc: error[E0701]: ...` with exit code 2.
pub fn read_source(path: &std::path::Path) -> Result<String, String> {
    crate::fsread::read_source_text(path).map_err(|e| e.to_string())
}

/// Index of one source text in a [`SourceMap`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct SourceId(pub u32);

/// A byte range `start..end` in one source.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Span {
    pub source: SourceId,
    pub start: u32,
    pub end: u32,
}

impl Span {
    pub fn new(source: SourceId, start: usize, end: usize) -> Span {
        Span { source, start: start as u32, end: end as u32 }
    }

    /// The smallest span covering both (both must be in the same source).
    pub fn to(self, other: Span) -> Span {
        debug_assert_eq!(self.source, other.source, "invariant: joined spans share a source");
        Span { source: self.source, start: self.start.min(other.start), end: self.end.max(other.end) }
    }

    pub fn range(self) -> std::ops::Range<usize> {
        self.start as usize..self.end as usize
    }
}

/// One source text and the name it is shown under.
#[derive(Clone, Debug)]
pub struct Source {
    /// Shown in diagnostics: a path relative to the working directory, or `<stdlib/...>`.
    pub name: String,
    pub text: String,
    /// Whether this source is part of the embedded standard library.
    pub is_stdlib: bool,
    /// Byte offset of the start of every line (line 0 starts at 0).
    line_starts: Vec<usize>,
    /// Cumulative (scalar values, UTF-16 units) before every multiple of [`MARK`] bytes.
    marks: Vec<(usize, usize)>,
}

/// Bytes between two checkpoints of the character counts (see [`Source::line_col`]).
const MARK: usize = 1024;

/// (Unicode scalar values, UTF-16 code units) in `bytes`, which may start or end inside a
/// character: a scalar value is counted at its first byte, and one of four bytes (the only ones
/// outside the basic plane) counts two UTF-16 units.
fn counts(bytes: &[u8]) -> (usize, usize) {
    let mut chars = 0;
    let mut wide = 0;
    for &b in bytes {
        chars += usize::from(b & 0xC0 != 0x80);
        wide += usize::from(b >= 0xF0);
    }
    (chars, chars + wide)
}

impl Source {
    fn new(name: String, text: String, is_stdlib: bool) -> Source {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        let bytes = text.as_bytes();
        let mut marks = Vec::with_capacity(bytes.len() / MARK + 1);
        let mut acc = (0, 0);
        marks.push(acc);
        for chunk in bytes.chunks(MARK) {
            let (c, u) = counts(chunk);
            acc = (acc.0 + c, acc.1 + u);
            if chunk.len() == MARK {
                marks.push(acc);
            }
        }
        Source { name, text, is_stdlib, line_starts, marks }
    }

    /// (scalar values, UTF-16 units) in `text[..offset]`: O(1024) whatever the line length, so
    /// thousands of diagnostics on one long line cost linear time, not quadratic.
    fn prefix_counts(&self, offset: usize) -> (usize, usize) {
        let k = offset / MARK;
        let (c0, u0) = self.marks[k];
        let (c, u) = counts(&self.text.as_bytes()[k * MARK..offset]);
        (c0 + c, u0 + u)
    }

    /// 0-based index of the line that contains a byte offset (clamped to the text).
    pub fn line_index(&self, offset: usize) -> usize {
        let offset = offset.min(self.text.len());
        match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i - 1,
        }
    }

    /// Number of lines (a text ending in a newline has an empty last line).
    pub fn line_count(&self) -> usize {
        self.line_starts.len()
    }

    /// Byte range of a 0-based line, without its `\n`.
    pub fn line_range(&self, line: usize) -> std::ops::Range<usize> {
        let start = self.line_starts[line];
        let end = self.line_starts.get(line + 1).map_or(self.text.len(), |&next| next - 1);
        start..end
    }

    /// 1-based (line, column) of a byte offset; the column counts Unicode scalar values.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = self.line_index(offset);
        let start = self.line_starts[line];
        let col = self.prefix_counts(offset).0 - self.prefix_counts(start).0;
        (line + 1, col + 1)
    }

    /// 0-based (line, UTF-16 column) of a byte offset, as the Language Server Protocol counts.
    pub fn line_col_utf16(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = self.line_index(offset);
        let start = self.line_starts[line];
        let col = self.prefix_counts(offset).1 - self.prefix_counts(start).1;
        (line, col)
    }
}

/// All sources of one compilation.
#[derive(Clone, Debug, Default)]
pub struct SourceMap {
    sources: Vec<Source>,
}

impl SourceMap {
    pub fn new() -> SourceMap {
        SourceMap::default()
    }

    pub fn add(&mut self, name: impl Into<String>, text: impl Into<String>, is_stdlib: bool) -> SourceId {
        let id = SourceId(self.sources.len() as u32);
        self.sources.push(Source::new(name.into(), text.into(), is_stdlib));
        id
    }

    pub fn get(&self, id: SourceId) -> &Source {
        &self.sources[id.0 as usize]
    }

    pub fn find(&self, name: &str) -> Option<SourceId> {
        self.sources.iter().position(|s| s.name == name).map(|i| SourceId(i as u32))
    }

    pub fn iter(&self) -> impl Iterator<Item = (SourceId, &Source)> {
        self.sources.iter().enumerate().map(|(i, s)| (SourceId(i as u32), s))
    }

    pub fn len(&self) -> usize {
        self.sources.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sources.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_chars_and_utf16() {
        let mut map = SourceMap::new();
        let id = map.add("a.isl", "ab\n□ ◇ x\n", false);
        let src = map.get(id);
        let x = src.text.find('x').unwrap();
        assert_eq!(src.line_col(x), (2, 5));
        assert_eq!(src.line_col_utf16(x), (1, 4));
        assert_eq!(src.line_col(0), (1, 1));
        assert_eq!(src.line_col(src.text.len()), (3, 1));
    }

    #[test]
    fn line_col_on_a_long_line_matches_counting_chars() {
        // Checkpoints every 1024 bytes fall inside multi-byte characters; columns stay exact.
        let line: String = (0..5000).map(|i| ["a", "□", "😀", "é"][i % 4]).collect();
        let text = format!("x\n{line}\ny");
        let mut map = SourceMap::new();
        let id = map.add("a.isl", text.clone(), false);
        let src = map.get(id);
        for (k, (off, _)) in text.char_indices().enumerate().step_by(97) {
            let start = text[..off].rfind('\n').map_or(0, |i| i + 1);
            let chars = text[start..off].chars().count();
            let units = text[start..off].encode_utf16().count();
            let line_no = text[..off].matches('\n').count();
            assert_eq!(src.line_col(off), (line_no + 1, chars + 1), "char {k}");
            assert_eq!(src.line_col_utf16(off), (line_no, units), "char {k}");
        }
        assert_eq!(src.line_range(1), 2..2 + line.len());
        assert_eq!(src.line_index(text.len()), 2);
    }
}
