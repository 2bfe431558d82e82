//! Reading STL triangle lists, binary or ASCII, from bytes.
//!
//! The binary layout: an 80-byte header, the triangle count as a little-endian `u32`, then
//! 50 bytes per triangle (the stored normal and the three vertices as twelve little-endian
//! `f32`, then a `u16` attribute). The ASCII layout:
//! `solid NAME`, then per triangle `facet normal nx ny nz` `outer loop` `vertex x y z` (three
//! times) `endloop` `endfacet`, and `endsolid NAME`. The stored normals are read past and
//! ignored: a triangle's orientation is its vertex order.

use crate::Vec3;

/// Bytes before the first binary triangle: the 80-byte header and the `u32` count.
const BINARY_PREAMBLE: usize = 84;
/// Bytes per binary triangle: normal and three vertices (12 × `f32`) and a `u16` attribute.
const BINARY_RECORD: usize = 50;

/// Why bytes could not be read as an STL triangle list.
///
/// Triangle and vertex indices in the messages are 0-based; line numbers are 1-based.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StlError {
    /// The file holds no triangle.
    #[error("the STL data holds no triangle")]
    Empty,
    /// A binary file shorter than its header and triangle count say it is.
    #[error("binary STL truncated: {expected} bytes expected for its triangle count, {found} found")]
    Truncated {
        /// Bytes the header and the triangle count call for.
        expected: u64,
        /// Bytes present.
        found: u64,
    },
    /// An ASCII file with a token out of place.
    #[error("ASCII STL line {line}: expected {expected}, found `{found}`")]
    Syntax {
        /// 1-based line number of the token.
        line: usize,
        /// What the grammar called for there.
        expected: &'static str,
        /// The token found (at most 40 characters of it).
        found: String,
    },
    /// An ASCII file ending in the middle of a solid.
    #[error("ASCII STL ends at line {line} where {expected} was expected")]
    UnexpectedEnd {
        /// 1-based number of the last line.
        line: usize,
        /// What the grammar called for there.
        expected: &'static str,
    },
    /// A vertex coordinate that is NaN or infinite.
    #[error("STL triangle {triangle} (0-based), vertex {vertex}: coordinate {value} is not finite")]
    NonFinite {
        /// 0-based index of the triangle in the file.
        triangle: usize,
        /// 0-based index of the vertex in the triangle (0, 1 or 2).
        vertex: usize,
        /// The offending coordinate.
        value: f64,
    },
}

/// Reads an STL triangle list, binary or ASCII, from its bytes (lengths in the file's own
/// unit).
///
/// Each triangle's vertices are returned in file order; the stored normals are ignored. Data
/// that starts with `solid` is read as ASCII unless its length is exactly that of a binary
/// file with the count its bytes 80–83 give (binary files whose header starts with `solid`
/// exist); if it does not parse as ASCII and holds bytes no text file has (NUL or control
/// characters), it is read as binary. Bytes after the last binary triangle are ignored.
///
/// # Errors
/// [`StlError`]: no triangle, a truncated binary file, an ASCII token out of place (with its
/// line), or a coordinate that is not finite (with its triangle and vertex).
pub fn parse_stl(bytes: &[u8]) -> Result<Vec<[Vec3; 3]>, StlError> {
    let binary_count = binary_count(bytes);
    let exact_binary = binary_count
        .is_some_and(|count| bytes.len() as u64 == BINARY_PREAMBLE as u64 + BINARY_RECORD as u64 * u64::from(count));
    if !exact_binary && bytes.starts_with(b"solid") {
        match parse_ascii(bytes) {
            Ok(triangles) => return Ok(triangles),
            Err(error) => {
                if is_text(bytes) {
                    return Err(error);
                }
            }
        }
    }
    parse_binary(bytes)
}

/// The triangle count of a binary file, if the data is long enough to hold one.
fn binary_count(bytes: &[u8]) -> Option<u32> {
    let count: [u8; 4] = bytes.get(80..BINARY_PREAMBLE)?.try_into().ok()?;
    Some(u32::from_le_bytes(count))
}

/// Whether the data could be a text file: no NUL and no control character but whitespace.
fn is_text(bytes: &[u8]) -> bool {
    bytes.iter().all(|&b| b >= 0x20 || matches!(b, b'\t' | b'\n' | b'\r' | 0x0c))
}

fn parse_binary(bytes: &[u8]) -> Result<Vec<[Vec3; 3]>, StlError> {
    let found = bytes.len() as u64;
    let Some(count) = binary_count(bytes) else {
        return Err(StlError::Truncated { expected: BINARY_PREAMBLE as u64, found });
    };
    if count == 0 {
        return Err(StlError::Empty);
    }
    let expected = BINARY_PREAMBLE as u64 + BINARY_RECORD as u64 * u64::from(count);
    if found < expected {
        return Err(StlError::Truncated { expected, found });
    }
    let records = bytes[BINARY_PREAMBLE..].chunks_exact(BINARY_RECORD).take(count as usize);
    let mut triangles = Vec::with_capacity(count as usize);
    for (triangle, record) in records.enumerate() {
        let mut vertices = [Vec3::zeros(); 3];
        for (vertex, corner) in vertices.iter_mut().enumerate() {
            for (axis, coordinate) in corner.iter_mut().enumerate() {
                // Skip the 12-byte normal; 12 bytes per vertex, 4 per coordinate.
                let at = 12 + 12 * vertex + 4 * axis;
                let raw: [u8; 4] = record[at..at + 4].try_into().expect("4-byte slice");
                let value = f64::from(f32::from_le_bytes(raw));
                if !value.is_finite() {
                    return Err(StlError::NonFinite { triangle, vertex, value });
                }
                *coordinate = value;
            }
        }
        triangles.push(vertices);
    }
    Ok(triangles)
}

/// Whitespace-separated tokens with their 1-based line numbers.
struct Tokens<'a> {
    text: &'a [u8],
    at: usize,
    line: usize,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a [u8]) -> Self {
        Tokens { text, at: 0, line: 1 }
    }

    /// Skips whitespace, counting line feeds.
    fn skip_space(&mut self) {
        while let Some(&b) = self.text.get(self.at) {
            if !b.is_ascii_whitespace() {
                break;
            }
            if b == b'\n' {
                self.line += 1;
            }
            self.at += 1;
        }
    }

    /// The next token and its line, or `None` at the end.
    fn next_token(&mut self) -> Option<(&'a [u8], usize)> {
        self.skip_space();
        let start = self.at;
        while self.text.get(self.at).is_some_and(|b| !b.is_ascii_whitespace()) {
            self.at += 1;
        }
        (self.at > start).then(|| (&self.text[start..self.at], self.line))
    }

    /// Skips the rest of the current line (a solid's name).
    fn skip_line(&mut self) {
        while let Some(&b) = self.text.get(self.at) {
            if b == b'\n' {
                break;
            }
            self.at += 1;
        }
    }

    /// The next token, which must be `word` (ASCII case ignored).
    fn expect(&mut self, word: &'static str) -> Result<(), StlError> {
        let (token, line) = self.require(word)?;
        if token.eq_ignore_ascii_case(word.as_bytes()) { Ok(()) } else { Err(syntax(line, word, token)) }
    }

    /// The next token, or the error that the file ends where `expected` was due.
    fn require(&mut self, expected: &'static str) -> Result<(&'a [u8], usize), StlError> {
        self.next_token().ok_or(StlError::UnexpectedEnd { line: self.line, expected })
    }

    /// The next token as a number.
    fn number(&mut self) -> Result<f64, StlError> {
        let (token, line) = self.require("a number")?;
        std::str::from_utf8(token)
            .ok()
            .and_then(|s| s.parse::<f64>().ok())
            .ok_or_else(|| syntax(line, "a number", token))
    }
}

fn syntax(line: usize, expected: &'static str, token: &[u8]) -> StlError {
    let text = String::from_utf8_lossy(token);
    StlError::Syntax { line, expected, found: text.chars().take(40).collect() }
}

fn parse_ascii(bytes: &[u8]) -> Result<Vec<[Vec3; 3]>, StlError> {
    let mut tokens = Tokens::new(bytes);
    let mut triangles = Vec::new();
    // One or more solids, each `solid NAME ... endsolid NAME`.
    tokens.expect("solid")?;
    loop {
        tokens.skip_line();
        loop {
            let (token, line) = tokens.require("`facet` or `endsolid`")?;
            if token.eq_ignore_ascii_case(b"endsolid") {
                tokens.skip_line();
                break;
            }
            if !token.eq_ignore_ascii_case(b"facet") {
                return Err(syntax(line, "`facet` or `endsolid`", token));
            }
            tokens.expect("normal")?;
            for _ in 0..3 {
                tokens.number()?; // the stored normal, ignored
            }
            tokens.expect("outer")?;
            tokens.expect("loop")?;
            let triangle = triangles.len();
            let mut vertices = [Vec3::zeros(); 3];
            for (vertex, corner) in vertices.iter_mut().enumerate() {
                tokens.expect("vertex")?;
                for coordinate in corner.iter_mut() {
                    let value = tokens.number()?;
                    if !value.is_finite() {
                        return Err(StlError::NonFinite { triangle, vertex, value });
                    }
                    *coordinate = value;
                }
            }
            tokens.expect("endloop")?;
            tokens.expect("endfacet")?;
            triangles.push(vertices);
        }
        match tokens.next_token() {
            None => break,
            Some((token, _)) if token.eq_ignore_ascii_case(b"solid") => {}
            Some((token, line)) => return Err(syntax(line, "`solid` or the end of the file", token)),
        }
    }
    if triangles.is_empty() {
        return Err(StlError::Empty);
    }
    Ok(triangles)
}
