//! Reading the project's CSV files (`energy.csv`, `collisions.csv`, start files, the study's
//! tables) with the `csv` crate, line by line with bounded memory; writing stays hand-written so
//! that outputs are byte-stable.

use dem_analysis::dump::{LineError, MAX_LINE_BYTES};
use std::io::{self, Read};

/// The lines of a CSV text as the run writes them and a user may give them, read with the `csv`
/// crate: fields separated by commas, one record a line (ended by `\n` or `\r\n`; a final line
/// needs no end), empty lines skipped, records of any length (the caller compares them with the
/// header), no quoting: `"` is a character like any other, so a quoted number is no number and a
/// quoted comma separates fields. A UTF-8 byte-order mark is part of the first field.
///
/// Memory stays bounded on any input: a line is never read beyond
/// [`MAX_LINE_BYTES`] bytes (its `\n` included), as with
/// [`CappedLines`](dem_analysis::dump::CappedLines); a longer line, a line that is not UTF-8
/// text and a read error are a [`LineError`] that names the line (from 1).
///
/// ```
/// use dem_scenario::csv_lines::CsvLines;
///
/// let mut lines = CsvLines::new("a,b\r\n\n1,\"2\"\n3".as_bytes());
/// assert_eq!(lines.header().unwrap(), Some(vec!["a".to_string(), "b".to_string()]));
/// assert_eq!(lines.next_record().unwrap(), Some((3, vec!["1", "\"2\""])));
/// assert_eq!(lines.next_record().unwrap(), Some((4, vec!["3"])));
/// assert_eq!(lines.next_record().unwrap(), None);
/// ```
pub struct CsvLines<R: Read> {
    reader: csv::Reader<LineBound<R>>,
    record: csv::ByteRecord,
    /// The line of a record read by [`CsvLines::header`] that is not the header (line 1 was
    /// empty), given by the next [`CsvLines::next_record`].
    pending: Option<usize>,
}

impl<R: Read> CsvLines<R> {
    /// The lines of `reader`.
    pub fn new(reader: R) -> Self {
        let bound = LineBound { inner: reader, line: 1, length: 0, last: None, done: false, error: None };
        let reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .quoting(false)
            .terminator(csv::Terminator::Any(b'\n'))
            .from_reader(bound);
        Self { reader, record: csv::ByteRecord::new(), pending: None }
    }

    /// The fields of line 1, to be read before any record: `None` for an empty input, one empty
    /// field where line 1 is empty.
    pub fn header(&mut self) -> Result<Option<Vec<String>>, LineError> {
        match self.read()? {
            Some(1) => Ok(Some(self.fields(1)?.into_iter().map(str::to_string).collect())),
            Some(line) => {
                self.pending = Some(line);
                Ok(Some(vec![String::new()]))
            }
            None => Ok(self.reader.get_ref().last.is_some().then(|| vec![String::new()])),
        }
    }

    /// The next line that is not empty, as its number (from 1) and its fields (the last without
    /// a line end's `\r`); `None` at the end of the input.
    pub fn next_record(&mut self) -> Result<Option<(usize, Vec<&str>)>, LineError> {
        let line = match self.pending.take() {
            Some(line) => line,
            None => match self.read()? {
                Some(line) => line,
                None => return Ok(None),
            },
        };
        Ok(Some((line, self.fields(line)?)))
    }

    /// Reads the next record; its line (from 1), `None` at the end.
    fn read(&mut self) -> Result<Option<usize>, LineError> {
        match self.reader.read_byte_record(&mut self.record) {
            // Every record ends with a `\n` (`LineBound` ends the last line), which the reader
            // has counted.
            Ok(true) => Ok(Some(self.reader.position().line() as usize - 1)),
            Ok(false) => Ok(None),
            Err(e) => {
                let line = self.reader.position().line() as usize;
                // `LineBound`'s errors are `LineError`s; with these settings and byte records,
                // the reader has no error of its own (lengths, UTF-8).
                Err(match e.into_kind() {
                    csv::ErrorKind::Io(io) => match io.into_inner().map(|inner| inner.downcast::<LineError>()) {
                        Some(Ok(e)) => *e,
                        Some(Err(inner)) => LineError::Io { line, source: io::Error::other(inner) },
                        None => LineError::Io { line, source: io::Error::other("read error") },
                    },
                    kind => LineError::Io { line, source: io::Error::other(format!("{kind:?}")) },
                })
            }
        }
    }

    /// The fields of the record last read, of line `line`.
    fn fields(&self, line: usize) -> Result<Vec<&str>, LineError> {
        let mut fields: Vec<&str> = self
            .record
            .iter()
            .map(std::str::from_utf8)
            .collect::<Result<_, _>>()
            .map_err(|_| LineError::NotUtf8 { line })?;
        if let Some(last) = fields.last_mut() {
            *last = last.trim_end_matches('\r');
        }
        Ok(fields)
    }
}

/// A reader that refuses a line longer than [`MAX_LINE_BYTES`] (the bytes before it are given
/// first, then the error) and ends the last line with a `\n` where the input does not; its
/// errors are [`LineError`]s that name the line. Its first read gives one byte: the csv reader
/// would skip a UTF-8 byte-order mark where its first read holds one whole (and take the input
/// for ended where that is all the read holds), so a mark is part of the first field, always.
struct LineBound<R> {
    inner: R,
    /// The line being read, from 1.
    line: usize,
    /// Its bytes so far.
    length: usize,
    /// The last byte given, `None` before the first.
    last: Option<u8>,
    /// The input has ended.
    done: bool,
    /// An error to give at the next read.
    error: Option<LineError>,
}

impl<R: Read> LineBound<R> {
    /// One read of the input into `buf`.
    fn read_inner(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            match self.inner.read(buf) {
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(source) => return Err(io::Error::other(LineError::Io { line: self.line, source })),
                ok => return ok,
            }
        }
    }
}

impl<R: Read> Read for LineBound<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if let Some(e) = self.error.take() {
            return Err(io::Error::other(e));
        }
        if self.done || buf.is_empty() {
            return Ok(0);
        }
        // The first byte alone, then as much as the input gives.
        let n = if self.last.is_none() { self.read_inner(&mut buf[..1])? } else { self.read_inner(buf)? };
        if n == 0 {
            self.done = true;
            if self.last.is_some_and(|b| b != b'\n') {
                buf[0] = b'\n';
                return Ok(1);
            }
            return Ok(0);
        }
        for (k, &b) in buf[..n].iter().enumerate() {
            self.length += 1;
            if self.length > MAX_LINE_BYTES {
                let e = LineError::TooLong { line: self.line };
                if k == 0 {
                    return Err(io::Error::other(e));
                }
                self.error = Some(e);
                self.last = Some(buf[k - 1]);
                return Ok(k);
            }
            if b == b'\n' {
                self.line += 1;
                self.length = 0;
            }
        }
        self.last = Some(buf[n - 1]);
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record: its line and fields.
    type Row = (usize, Vec<String>);

    /// Every record of `text` as (line, fields), read through a reader that gives one byte at
    /// a time (each read ends inside a line).
    fn records(text: &[u8]) -> Result<(Option<Vec<String>>, Vec<Row>), LineError> {
        struct Trickle<'a>(&'a [u8]);
        impl Read for Trickle<'_> {
            fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
                let n = self.0.len().min(buf.len()).min(1);
                buf[..n].copy_from_slice(&self.0[..n]);
                self.0 = &self.0[n..];
                Ok(n)
            }
        }
        let mut lines = CsvLines::new(Trickle(text));
        let header = lines.header()?;
        let mut rows = Vec::new();
        while let Some((n, fields)) = lines.next_record()? {
            rows.push((n, fields.into_iter().map(str::to_string).collect()));
        }
        Ok((header, rows))
    }

    fn row(n: usize, fields: &[&str]) -> Row {
        (n, fields.iter().map(|f| f.to_string()).collect())
    }

    fn strings(fields: &[&str]) -> Option<Vec<String>> {
        Some(fields.iter().map(|f| f.to_string()).collect())
    }

    #[test]
    fn lines_are_numbered_from_1_across_empty_lines_and_line_ends() {
        let (header, rows) = records(b"a,b\r\n\n1,2\r\n\r\n  \n3,,4\n\n\n5").unwrap();
        assert_eq!(header, strings(&["a", "b"]));
        // Line 4 is `\r` alone: one empty field, as a line; line 5 holds two spaces.
        assert_eq!(
            rows,
            vec![row(3, &["1", "2"]), row(4, &[""]), row(5, &["  "]), row(6, &["3", "", "4"]), row(9, &["5"])]
        );
    }

    #[test]
    fn quotes_are_ordinary_characters() {
        let (header, rows) = records(b"x,y\n\"1,5\",\"2\"\n'3'\n").unwrap();
        assert_eq!(header, strings(&["x", "y"]));
        assert_eq!(rows, vec![row(2, &["\"1", "5\"", "\"2\""]), row(3, &["'3'"])]);
    }

    #[test]
    fn an_empty_first_line_is_an_empty_header() {
        assert_eq!(records(b"").unwrap(), (None, vec![]));
        assert_eq!(records(b"\n").unwrap(), (strings(&[""]), vec![]));
        assert_eq!(records(b"\n\na,b\n1\n").unwrap(), (strings(&[""]), vec![row(3, &["a", "b"]), row(4, &["1"])]));
        // A byte-order mark is part of the first field, however the input comes.
        let bom = b"\xef\xbb\xbfa,b\n1\n";
        let marked = (strings(&["\u{feff}a", "b"]), vec![row(2, &["1"])]);
        assert_eq!(records(bom).unwrap(), marked);
        let mut lines = CsvLines::new(&bom[..]);
        assert_eq!(lines.header().unwrap(), marked.0);
        assert_eq!(lines.next_record().unwrap(), Some((2, vec!["1"])));
    }

    #[test]
    fn a_line_longer_than_the_limit_is_refused_after_the_lines_before() {
        // The limit counts the line's bytes with its `\n`.
        let longest = format!("h\n{}\n", "7".repeat(MAX_LINE_BYTES - 1));
        assert_eq!(records(longest.as_bytes()).unwrap().1.len(), 1);
        let last_unended = format!("h\n{}", "7".repeat(MAX_LINE_BYTES));
        assert_eq!(records(last_unended.as_bytes()).unwrap().1.len(), 1);
        let long = format!("h\n1\n{}\n2\n", "7".repeat(MAX_LINE_BYTES));
        let mut lines = CsvLines::new(long.as_bytes());
        assert_eq!(lines.header().unwrap(), strings(&["h"]));
        assert_eq!(lines.next_record().unwrap(), Some((2, vec!["1"])));
        assert!(matches!(lines.next_record(), Err(LineError::TooLong { line: 3 })));
        // An endless line without a line end.
        let endless = io::repeat(b'7');
        assert!(matches!(CsvLines::new(endless).header(), Err(LineError::TooLong { line: 1 })));
    }

    #[test]
    fn a_line_that_is_not_utf8_is_named() {
        assert!(matches!(records(b"a\n1\n\n2\xff,3\n"), Err(LineError::NotUtf8 { line: 4 })));
        assert!(matches!(records(b"\xc3,a\n"), Err(LineError::NotUtf8 { line: 1 })));
    }

    #[test]
    fn a_read_error_names_the_line() {
        struct Failing;
        impl Read for Failing {
            fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
                Err(io::Error::other("disk on fire"))
            }
        }
        let failing = (&b"a,b\n1,2\n3"[..]).chain(Failing);
        let mut lines = CsvLines::new(failing);
        assert_eq!(lines.header().unwrap(), strings(&["a", "b"]));
        assert_eq!(lines.next_record().unwrap(), Some((2, vec!["1", "2"])));
        let e = lines.next_record().unwrap_err();
        assert!(matches!(e, LineError::Io { line: 3, .. }), "{e}");
        assert!(e.to_string().contains("disk on fire"), "{e}");
    }
}
