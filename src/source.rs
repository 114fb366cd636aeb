//! Sources and byte spans.
//!
//! Every AST node and every diagnostic label points into a [`SourceMap`] through a [`Span`]:
//! a byte range (pest gives byte offsets; we keep them, never char offsets) in one [`SourceId`].
//! User files are registered by the CLI or by tests; stdlib modules are registered under
//! pseudo-paths such as `<stdlib/models/bicycle5d.isl>`. The library itself does no file I/O.

use serde::{Deserialize, Serialize};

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
}

impl Source {
    /// 1-based (line, column) of a byte offset; the column counts Unicode scalar values.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i - 1,
        };
        let start = self.line_starts[line];
        let col = self.text.get(start..offset).map_or(offset - start, |s| s.chars().count());
        (line + 1, col + 1)
    }

    /// 0-based (line, UTF-16 column) of a byte offset, as the Language Server Protocol counts.
    pub fn line_col_utf16(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i - 1,
        };
        let start = self.line_starts[line];
        let col = self.text.get(start..offset).map_or(0, |s| s.encode_utf16().count());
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
        let text = text.into();
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        let id = SourceId(self.sources.len() as u32);
        self.sources.push(Source { name: name.into(), text, is_stdlib, line_starts });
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
}
