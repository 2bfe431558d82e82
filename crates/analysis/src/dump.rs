//! The LAMMPS text dump format (`dump custom`), one frame at a time: [`write_frame`] writes
//! it, [`DumpReader`] (or [`read_frames`]) reads it back.
//!
//! ```text
//! ITEM: TIMESTEP
//! 1000
//! ITEM: NUMBER OF ATOMS
//! 2
//! ITEM: BOX BOUNDS pp pp ff
//! 0 40
//! 0 40
//! -0.3 1000
//! ITEM: ATOMS id radius x y z vx vy vz omegax omegay omegaz
//! ...
//! ```
//!
//! OVITO and LAMMPS's `read_dump` open it. Values are written with Rust's shortest
//! round-trip formatting, so a frame read back gives the same `f64`s.
//!
//! The reader finds the columns by name in the `ITEM: ATOMS` header, in any order, so it reads
//! our own frames as well as LAMMPS's `dump custom ... id x y z vx vy vz omegax omegay omegaz`
//! with or without `radius` (or `diameter`) and `mass`; other columns (`type`, `fx`, ...) are
//! ignored. A missing size column takes the caller's default diameter and a missing `mass`
//! column the caller's density (mass = ρ π d³/6); every particle is a solid sphere,
//! `I = (2/5) m R²`. Malformed input of any kind is an error naming the line and what was
//! expected, never a panic.
//!
//! Resources are bounded whatever the input: a line longer than [`MAX_LINE_BYTES`] is an
//! error (it is never read whole), a frame may announce at most [`MAX_ATOMS_PER_FRAME`] atoms,
//! and memory is never reserved from the announced count. Every atom must lie inside the
//! frame's box bounds, give or take one box length on each side (LAMMPS writes atoms slightly
//! outside a periodic box between re-neighbourings); an unwrapped coordinate (`xu`, `yu`) of a
//! periodic axis is not checked.

use dem_core::{Particle, Vec3};
use std::collections::HashSet;
use std::io::{self, BufRead, Write};
use thiserror::Error;

/// Longest line the reader accepts, in bytes (newline included): atom lines of a dump are a
/// few hundred bytes.
pub const MAX_LINE_BYTES: usize = 65_536;

/// Most atoms a frame may announce in `ITEM: NUMBER OF ATOMS` (the most `dem run` simulates,
/// `dem_cli::validate::MAX_PARTICLES`).
pub const MAX_ATOMS_PER_FRAME: usize = 20_000_000;

/// Column header of the frames written by [`write_frame`].
pub const ATOM_COLUMNS: &str = "id radius x y z vx vy vz omegax omegay omegaz";

/// Box bounds of a frame (length): `x`, `y` in `[0, lx)`, `[0, ly)` (each periodic or not),
/// fixed `z`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DumpBox {
    /// Period (or side) along x.
    pub lx: f64,
    /// Period (or side) along y.
    pub ly: f64,
    /// Whether x and y are periodic (`pp` in the dump; `ff` for a walled axis).
    pub periodic: [bool; 2],
    /// Lower z bound (e.g. the base's lowest position).
    pub z_low: f64,
    /// Upper z bound (e.g. the lid).
    pub z_high: f64,
}

/// Writes one frame at time step `step`, particles in ascending id order.
pub fn write_frame<W: Write>(out: &mut W, step: u64, bounds: &DumpBox, particles: &[Particle]) -> io::Result<()> {
    let mut sorted: Vec<&Particle> = particles.iter().collect();
    sorted.sort_unstable_by_key(|p| p.id);
    writeln!(out, "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{}", sorted.len())?;
    let flag = |periodic: bool| if periodic { "pp" } else { "ff" };
    writeln!(out, "ITEM: BOX BOUNDS {} {} ff", flag(bounds.periodic[0]), flag(bounds.periodic[1]))?;
    writeln!(out, "0 {}\n0 {}\n{} {}", bounds.lx, bounds.ly, bounds.z_low, bounds.z_high)?;
    writeln!(out, "ITEM: ATOMS {ATOM_COLUMNS}")?;
    for p in sorted {
        let (x, v, w) = (p.position, p.velocity, p.angular_velocity);
        writeln!(out, "{} {} {} {} {} {} {} {} {} {} {}", p.id, p.radius, x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z)?;
    }
    Ok(())
}

/// Box bounds of a frame read from a dump (length), with the boundary flags of the
/// `ITEM: BOX BOUNDS` line (`pp` = periodic; anything else, `ff`, `fs`, `sm`, ..., is not).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxBounds {
    /// Lower bounds `[xlo, ylo, zlo]` (length).
    pub lo: [f64; 3],
    /// Upper bounds `[xhi, yhi, zhi]` (length).
    pub hi: [f64; 3],
    /// Whether each axis is periodic.
    pub periodic: [bool; 3],
}

impl BoxBounds {
    /// Edge lengths `hi − lo` (length).
    pub fn lengths(&self) -> [f64; 3] {
        [self.hi[0] - self.lo[0], self.hi[1] - self.lo[1], self.hi[2] - self.lo[2]]
    }
}

impl From<&DumpBox> for BoxBounds {
    /// The bounds [`write_frame`] writes for `b`: `[0, lx) × [0, ly)` with its periodicity,
    /// fixed z.
    fn from(b: &DumpBox) -> Self {
        Self { lo: [0.0, 0.0, b.z_low], hi: [b.lx, b.ly, b.z_high], periodic: [b.periodic[0], b.periodic[1], false] }
    }
}

/// One frame of a dump.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Time step number of the frame.
    pub timestep: u64,
    /// Simulation time of the frame, if the dump has an `ITEM: TIME` (time).
    pub time: Option<f64>,
    /// Box bounds and periodicity.
    pub bounds: BoxBounds,
    /// The particles, in the file's order (not sorted; ids are unique within a frame).
    pub particles: Vec<Particle>,
}

/// What to assume for quantities a dump does not carry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReadOptions {
    /// Diameter of every particle when there is no `radius` or `diameter` column (length).
    pub default_diameter: f64,
    /// Material density when there is no `mass` column (mass/length³).
    pub density: f64,
}

impl Default for ReadOptions {
    /// Reduced units: `d = 1` and `m = 1`, i.e. ρ = 6/π.
    fn default() -> Self {
        Self { default_diameter: 1.0, density: 6.0 / std::f64::consts::PI }
    }
}

/// A malformed or unreadable dump. Line numbers count from 1.
#[derive(Debug, Error)]
pub enum DumpError {
    /// The underlying reader failed (including input that is not UTF-8).
    #[error("line {line}: read error: {source}")]
    Io {
        /// Line being read.
        line: usize,
        /// The I/O error.
        #[source]
        source: io::Error,
    },
    /// The input ended inside a frame.
    #[error("line {line}: expected {expected}, found end of input")]
    UnexpectedEnd {
        /// Line that was expected.
        line: usize,
        /// What it should have held.
        expected: String,
    },
    /// A line does not hold what the format requires there.
    #[error("line {line}: expected {expected}, found `{found}`")]
    Malformed {
        /// The offending line.
        line: usize,
        /// What it should have held.
        expected: String,
        /// The start of what it held.
        found: String,
    },
    /// A line longer than [`MAX_LINE_BYTES`] (the input is probably not a text dump).
    #[error("line {line}: longer than {limit} bytes: not a LAMMPS text dump")]
    LineTooLong {
        /// The offending line.
        line: usize,
        /// The limit, [`MAX_LINE_BYTES`].
        limit: usize,
    },
    /// An atom outside its frame's box bounds by more than one box length.
    #[error(
        "line {line}: atom {id} has {axis} = {}, outside the frame's box bounds [{}, {}] by more than the box length {}",
        short(*.value), short(*.lo), short(*.hi), short(*.length)
    )]
    OutsideBox {
        /// The atom's line.
        line: usize,
        /// The atom's id.
        id: u64,
        /// The coordinate: `x`, `y` or `z`.
        axis: char,
        /// Its value (length).
        value: f64,
        /// Lower bound of the box along that axis (length).
        lo: f64,
        /// Upper bound (length).
        hi: f64,
        /// `hi − lo` (length).
        length: f64,
    },
}

/// Column indices of the quantities the reader uses, from an `ITEM: ATOMS` header.
#[derive(Clone, Copy, Debug)]
struct Columns {
    count: usize,
    id: usize,
    position: [usize; 3],
    velocity: [usize; 3],
    angular_velocity: [usize; 3],
    /// Index and whether it is a diameter (else a radius).
    size: Option<(usize, bool)>,
    mass: Option<usize>,
    /// Whether each position column is unwrapped (`xu`, `yu`, `zu`).
    unwrapped: [bool; 3],
}

impl Columns {
    fn parse(names: &[&str]) -> Result<Self, String> {
        let find = |alternatives: &[&str]| names.iter().position(|n| alternatives.contains(n));
        let need = |alternatives: &[&str]| find(alternatives).ok_or_else(|| format!("a `{}` column", alternatives[0]));
        let size = match (find(&["radius"]), find(&["diameter"])) {
            (Some(i), _) => Some((i, false)),
            (None, Some(i)) => Some((i, true)),
            (None, None) => None,
        };
        Ok(Self {
            count: names.len(),
            id: need(&["id"])?,
            position: [need(&["x", "xu"])?, need(&["y", "yu"])?, need(&["z", "zu"])?],
            velocity: [need(&["vx"])?, need(&["vy"])?, need(&["vz"])?],
            angular_velocity: [need(&["omegax"])?, need(&["omegay"])?, need(&["omegaz"])?],
            size,
            mass: find(&["mass"]),
            unwrapped: [!names.contains(&"x"), !names.contains(&"y"), !names.contains(&"z")],
        })
    }
}

/// Streams [`Frame`]s from a LAMMPS text dump. Each item is a frame or the first error; after
/// an error the iterator ends.
///
/// ```
/// use dem_analysis::dump::{DumpReader, ReadOptions};
///
/// let text = "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp ff\n0 40\n0 40\n0 100\n\
///             ITEM: ATOMS id x y z vx vy vz omegax omegay omegaz\n3 1 2 3 0 0 -1 0 0 0\n";
/// let frames: Vec<_> = DumpReader::new(text.as_bytes(), ReadOptions::default()).collect::<Result<_, _>>().unwrap();
/// assert_eq!(frames[0].timestep, 5);
/// assert_eq!(frames[0].particles[0].id, 3);
/// assert_eq!(frames[0].particles[0].radius, 0.5); // the default diameter 1
/// ```
pub struct DumpReader<R: BufRead> {
    lines: CappedLines<R>,
    options: ReadOptions,
    line_number: usize,
    line: String,
    ids: HashSet<u64>,
    finished: bool,
}

/// Why line `line` (from 1) could not be read by [`CappedLines`].
#[derive(Debug, thiserror::Error)]
pub enum LineError {
    /// The reader failed.
    #[error("line {line}: read error: {source}")]
    Io {
        /// The line.
        line: usize,
        /// The I/O error.
        source: io::Error,
    },
    /// The line is longer than [`MAX_LINE_BYTES`].
    #[error("line {line}: longer than {MAX_LINE_BYTES} bytes")]
    TooLong {
        /// The line.
        line: usize,
    },
    /// The line is not UTF-8 text.
    #[error("line {line}: not UTF-8 text")]
    NotUtf8 {
        /// The line.
        line: usize,
    },
}

/// The lines of a text input, each read up to [`MAX_LINE_BYTES`] and never beyond: memory stays
/// bounded on any input (`/dev/zero`, a binary file, a sparse file without newlines).
///
/// ```
/// use dem_analysis::dump::CappedLines;
///
/// let mut lines = CappedLines::new("a,b\r\n1,2\n".as_bytes());
/// assert_eq!(lines.next_line().unwrap(), Some((1, "a,b")));
/// assert_eq!(lines.next_line().unwrap(), Some((2, "1,2")));
/// assert_eq!(lines.next_line().unwrap(), None);
/// ```
pub struct CappedLines<R: BufRead> {
    reader: R,
    bytes: Vec<u8>,
    /// Number of the line last read (from 1).
    number: usize,
}

impl<R: BufRead> CappedLines<R> {
    /// The lines of `reader`.
    pub fn new(reader: R) -> Self {
        Self { reader, bytes: Vec::new(), number: 0 }
    }

    /// The next line (without its `\n` or `\r\n`) and its number (from 1), `None` at the end.
    pub fn next_line(&mut self) -> Result<Option<(usize, &str)>, LineError> {
        self.bytes.clear();
        self.number += 1;
        loop {
            let available = match self.reader.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(source) => return Err(LineError::Io { line: self.number, source }),
            };
            if available.is_empty() {
                break;
            }
            let (take, done) = match available.iter().position(|&b| b == b'\n') {
                Some(k) => (k + 1, true),
                None => (available.len(), false),
            };
            if self.bytes.len() + take > MAX_LINE_BYTES {
                return Err(LineError::TooLong { line: self.number });
            }
            self.bytes.extend_from_slice(&available[..take]);
            self.reader.consume(take);
            if done {
                break;
            }
        }
        if self.bytes.is_empty() {
            return Ok(None);
        }
        let text = std::str::from_utf8(&self.bytes).map_err(|_| LineError::NotUtf8 { line: self.number })?;
        Ok(Some((self.number, text.trim_end_matches(['\n', '\r']))))
    }
}

/// `v` for a message: plain for moderate magnitudes, with an exponent (`1e300`) otherwise.
pub fn short(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-5..1e16).contains(&a) { format!("{v:e}") } else { format!("{v}") }
}

/// Shortens `s` for an error message.
fn excerpt(s: &str) -> String {
    const MAX: usize = 60;
    let t = s.trim_end();
    if t.chars().count() > MAX { format!("{}...", t.chars().take(MAX).collect::<String>()) } else { t.to_string() }
}

impl<R: BufRead> DumpReader<R> {
    /// A reader of `reader` assuming `options` for what the dump lacks.
    pub fn new(reader: R, options: ReadOptions) -> Self {
        Self {
            lines: CappedLines::new(reader),
            options,
            line_number: 0,
            line: String::new(),
            ids: HashSet::new(),
            finished: false,
        }
    }

    /// Reads the next line into `self.line`; `Ok(false)` at the end of the input. A line is
    /// never read beyond [`MAX_LINE_BYTES`].
    fn next_line(&mut self) -> Result<bool, DumpError> {
        self.line.clear();
        self.line_number += 1;
        let line = self.line_number;
        match self.lines.next_line() {
            Ok(Some((_, text))) => {
                self.line.push_str(text);
                Ok(true)
            }
            Ok(None) => Ok(false),
            Err(LineError::TooLong { .. }) => Err(DumpError::LineTooLong { line, limit: MAX_LINE_BYTES }),
            Err(LineError::Io { source, .. }) => Err(DumpError::Io { line, source }),
            Err(LineError::NotUtf8 { .. }) => Err(DumpError::Io {
                line,
                source: io::Error::new(io::ErrorKind::InvalidData, "stream did not contain valid UTF-8"),
            }),
        }
    }

    /// Reads a line that must exist, holding `expected`.
    fn require_line(&mut self, expected: &str) -> Result<(), DumpError> {
        if self.next_line()? {
            Ok(())
        } else {
            Err(DumpError::UnexpectedEnd { line: self.line_number, expected: expected.to_string() })
        }
    }

    fn malformed(&self, expected: impl Into<String>) -> DumpError {
        DumpError::Malformed { line: self.line_number, expected: expected.into(), found: excerpt(&self.line) }
    }

    /// Reads a line that must be exactly the item header `item` (e.g. `ITEM: TIMESTEP`),
    /// optionally followed by words; returns the words after it.
    fn require_item(&mut self, item: &str) -> Result<String, DumpError> {
        self.require_line(&format!("`{item}`"))?;
        let trimmed = self.line.trim();
        match trimmed.strip_prefix(item) {
            Some(rest) if rest.is_empty() || rest.starts_with(char::is_whitespace) => Ok(rest.trim().to_string()),
            _ => Err(self.malformed(format!("`{item}`"))),
        }
    }

    /// Parses the whole (trimmed) current line as one value.
    fn parse_single<T: std::str::FromStr>(&self, expected: &str) -> Result<T, DumpError> {
        self.line.trim().parse().map_err(|_| self.malformed(expected))
    }

    fn read_frame_after_first_line(&mut self) -> Result<Frame, DumpError> {
        // Optional `ITEM: UNITS` and `ITEM: TIME` (dump_modify units/time yes) before TIMESTEP.
        let mut time = None;
        loop {
            let t = self.line.trim();
            if t == "ITEM: UNITS" {
                self.require_line("a units name")?;
            } else if t == "ITEM: TIME" {
                self.require_line("a time")?;
                time = Some(self.parse_finite("a time (number)")?);
            } else if t == "ITEM: TIMESTEP" {
                break;
            } else {
                return Err(self.malformed("`ITEM: TIMESTEP`"));
            }
            self.require_line("`ITEM: TIMESTEP`")?;
        }
        self.require_line("a time step number")?;
        let timestep: u64 = self.parse_single("a time step number (non-negative integer)")?;
        self.require_item("ITEM: NUMBER OF ATOMS")?;
        self.require_line("the number of atoms")?;
        let count: usize = self.parse_single("the number of atoms (non-negative integer)")?;
        if count > MAX_ATOMS_PER_FRAME {
            return Err(self.malformed(format!("the number of atoms, at most {MAX_ATOMS_PER_FRAME}")));
        }
        let flags = self.require_item("ITEM: BOX BOUNDS")?;
        let flags: Vec<&str> = flags.split_whitespace().collect();
        let periodic = match flags.as_slice() {
            [] => [false; 3],
            [a, b, c] => [*a == "pp", *b == "pp", *c == "pp"],
            _ => {
                return Err(self.malformed("`ITEM: BOX BOUNDS` with three boundary flags (orthogonal box)"));
            }
        };
        let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
        for axis in 0..3 {
            let what = ["xlo xhi", "ylo yhi", "zlo zhi"][axis];
            self.require_line(what)?;
            let mut words = self.line.split_whitespace();
            let pair = (words.next().map(str::parse::<f64>), words.next().map(str::parse::<f64>), words.next());
            match pair {
                (Some(Ok(a)), Some(Ok(b)), None) if a.is_finite() && b.is_finite() && a <= b => {
                    lo[axis] = a;
                    hi[axis] = b;
                }
                _ => return Err(self.malformed(format!("two finite bounds `{what}` with lo <= hi"))),
            }
        }
        let header = self.require_item("ITEM: ATOMS")?;
        let names: Vec<&str> = header.split_whitespace().collect();
        let columns = Columns::parse(&names).map_err(|e| self.malformed(format!("{e} in `ITEM: ATOMS`")))?;
        // Never trust the count for a large allocation.
        let mut particles = Vec::with_capacity(count.min(1 << 16));
        self.ids.clear();
        let mut values = vec![0.0_f64; columns.count];
        let bounds = BoxBounds { lo, hi, periodic };
        for _ in 0..count {
            self.require_line("an atom line")?;
            let particle = self.parse_atom(&columns, &mut values)?;
            self.check_inside(&particle, &columns, &bounds)?;
            if !self.ids.insert(particle.id) {
                return Err(self.malformed(format!("a unique atom id (id {} repeats)", particle.id)));
            }
            particles.push(particle);
        }
        Ok(Frame { timestep, time, bounds, particles })
    }

    /// Refuses an atom outside `bounds` by more than one box length along an axis (an
    /// unwrapped coordinate of a periodic axis is not checked).
    fn check_inside(&self, p: &Particle, columns: &Columns, bounds: &BoxBounds) -> Result<(), DumpError> {
        let x = [p.position.x, p.position.y, p.position.z];
        for axis in 0..3 {
            if bounds.periodic[axis] && columns.unwrapped[axis] {
                continue;
            }
            let (lo, hi) = (bounds.lo[axis], bounds.hi[axis]);
            let length = hi - lo;
            if !(x[axis] >= lo - length && x[axis] <= hi + length) {
                return Err(DumpError::OutsideBox {
                    line: self.line_number,
                    id: p.id,
                    axis: ['x', 'y', 'z'][axis],
                    value: x[axis],
                    lo,
                    hi,
                    length,
                });
            }
        }
        Ok(())
    }

    fn parse_finite(&self, expected: &str) -> Result<f64, DumpError> {
        let v: f64 = self.parse_single(expected)?;
        if v.is_finite() { Ok(v) } else { Err(self.malformed(expected)) }
    }

    /// Parses the current line as one atom with the header's `columns`.
    fn parse_atom(&self, columns: &Columns, values: &mut [f64]) -> Result<Particle, DumpError> {
        let expected = || format!("{} numbers per atom line", columns.count);
        let mut words = self.line.split_whitespace();
        let mut id = None;
        for (k, value) in values.iter_mut().enumerate() {
            let word = words.next().ok_or_else(|| self.malformed(expected()))?;
            if k == columns.id {
                id = Some(word.parse::<u64>().map_err(|_| self.malformed("a non-negative integer atom id"))?);
                continue;
            }
            *value = word.parse::<f64>().map_err(|_| self.malformed(format!("a number in column {}", k + 1)))?;
            if !value.is_finite() {
                return Err(self.malformed(format!("a finite number in column {}", k + 1)));
            }
        }
        if words.next().is_some() {
            return Err(self.malformed(expected()));
        }
        let id = id.ok_or_else(|| self.malformed(expected()))?;
        let vec = |c: [usize; 3]| Vec3::new(values[c[0]], values[c[1]], values[c[2]]);
        let radius = match columns.size {
            Some((i, true)) => 0.5 * values[i],
            Some((i, false)) => values[i],
            None => 0.5 * self.options.default_diameter,
        };
        if !(radius > 0.0 && radius.is_finite()) {
            return Err(self.malformed("a positive radius"));
        }
        let mass = match columns.mass {
            Some(i) => values[i],
            None => self.options.density * std::f64::consts::PI * (2.0 * radius).powi(3) / 6.0,
        };
        if !(mass > 0.0 && mass.is_finite()) {
            return Err(self.malformed("a positive mass"));
        }
        let mut p = Particle::solid_sphere(id, vec(columns.position), vec(columns.velocity), radius, mass);
        p.angular_velocity = vec(columns.angular_velocity);
        Ok(p)
    }
}

impl<R: BufRead> Iterator for DumpReader<R> {
    type Item = Result<Frame, DumpError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.finished {
            return None;
        }
        // Blank lines between frames and at the end are allowed.
        loop {
            match self.next_line() {
                Ok(false) => {
                    self.finished = true;
                    return None;
                }
                Ok(true) if self.line.trim().is_empty() => continue,
                Ok(true) => break,
                Err(e) => {
                    self.finished = true;
                    return Some(Err(e));
                }
            }
        }
        let frame = self.read_frame_after_first_line();
        if frame.is_err() {
            self.finished = true;
        }
        Some(frame)
    }
}

/// Reads every frame of a dump; the first malformed line is an error.
pub fn read_frames<R: BufRead>(reader: R, options: ReadOptions) -> Result<Vec<Frame>, DumpError> {
    DumpReader::new(reader, options).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::Vec3;

    #[test]
    fn frame_layout_and_round_trip() {
        let mut a = Particle::solid_sphere(7, Vec3::new(0.1, 0.2, 0.3), Vec3::new(1.0 / 3.0, -2.0, 0.0), 0.5, 1.0);
        a.angular_velocity = Vec3::new(0.0, 1e-17, -5.5);
        let b = Particle::solid_sphere(2, Vec3::new(1.0, 2.0, 3.0), Vec3::zeros(), 0.25, 0.125);
        let mut buf = Vec::new();
        let bounds = DumpBox { lx: 40.0, ly: 40.0, periodic: [true, true], z_low: -0.3, z_high: 1000.0 };
        write_frame(&mut buf, 12, &bounds, &[a, b]).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "ITEM: TIMESTEP");
        assert_eq!(lines[1], "12");
        assert_eq!(lines[3], "2");
        assert_eq!(lines[4], "ITEM: BOX BOUNDS pp pp ff");
        assert_eq!(lines[7], "-0.3 1000");
        assert_eq!(lines[8], "ITEM: ATOMS id radius x y z vx vy vz omegax omegay omegaz");
        assert!(lines[9].starts_with("2 0.25 "));
        let fields: Vec<f64> = lines[10].split(' ').map(|s| s.parse().unwrap()).collect();
        assert_eq!(fields[0], 7.0);
        assert_eq!(fields[5], 1.0 / 3.0);
        assert_eq!(fields[9], 1e-17);
        assert_eq!(fields.len(), 11);
    }

    fn sample_particles() -> Vec<Particle> {
        let mut a = Particle::solid_sphere(7, Vec3::new(0.1, 0.2, 0.3), Vec3::new(1.0 / 3.0, -2.0, 0.0), 0.5, 1.0);
        a.angular_velocity = Vec3::new(0.0, 1e-17, -5.5);
        let mut b = Particle::solid_sphere(2, Vec3::new(1.0, 2.0, 3.0), Vec3::zeros(), 0.25, 0.125);
        b.angular_velocity = Vec3::new(-1e300, 2.5, 0.1);
        vec![a, b]
    }

    #[test]
    fn read_back_what_was_written() {
        let particles = sample_particles();
        let bounds = DumpBox { lx: 40.0, ly: 30.0, periodic: [true, true], z_low: -0.3, z_high: 1000.0 };
        let mut buf = Vec::new();
        write_frame(&mut buf, 12, &bounds, &particles).unwrap();
        write_frame(&mut buf, 13, &bounds, &particles[..1]).unwrap();
        // Density chosen so the mass of each sphere differs from what is written: the
        // written frame carries no mass column, so masses come from the density.
        let options = ReadOptions { default_diameter: 9.0, density: 6.0 / std::f64::consts::PI };
        let frames = read_frames(buf.as_slice(), options).unwrap();
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[0].timestep, 12);
        assert_eq!(frames[1].timestep, 13);
        assert_eq!(frames[0].bounds, BoxBounds::from(&bounds));
        assert_eq!(frames[0].bounds.lengths(), [40.0, 30.0, 1000.3]);
        // Sorted by id on writing: b (id 2) first.
        let (rb, ra) = (&frames[0].particles[0], &frames[0].particles[1]);
        for (read, orig) in [(ra, &particles[0]), (rb, &particles[1])] {
            assert_eq!(read.id, orig.id);
            assert_eq!(read.position, orig.position);
            assert_eq!(read.velocity, orig.velocity);
            assert_eq!(read.angular_velocity, orig.angular_velocity);
            assert_eq!(read.radius, orig.radius);
            // m = ρ π d³/6 = d³ with ρ = 6/π.
            assert!((read.mass() - (2.0 * orig.radius).powi(3)).abs() < 1e-15);
        }
        assert_eq!(frames[1].particles.len(), 1);
    }

    #[test]
    fn lammps_columns_in_any_order_without_radius() {
        let text = "ITEM: UNITS\nlj\nITEM: TIME\n0.25\nITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n2\n\
                    ITEM: BOX BOUNDS pp pp fm\n-1 1\n-2 2\n0 10\n\
                    ITEM: ATOMS vz omegaz type id x y z vx vy omegax omegay mass\n\
                    3 6 1 10 0.5 0.25 1 1 2 4 5 2.0\n-3 -6 1 11 -0.5 -0.25 2 -1 -2 -4 -5 3.0\n\n";
        let options = ReadOptions { default_diameter: 0.8, density: 1.0 };
        let frames = read_frames(text.as_bytes(), options).unwrap();
        assert_eq!(frames.len(), 1);
        let f = &frames[0];
        assert_eq!((f.timestep, f.time), (100, Some(0.25)));
        assert_eq!(f.bounds.periodic, [true, true, false]);
        assert_eq!(f.bounds.lo, [-1.0, -2.0, 0.0]);
        let p = &f.particles[0];
        assert_eq!(p.id, 10);
        assert_eq!(p.position, Vec3::new(0.5, 0.25, 1.0));
        assert_eq!(p.velocity, Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(p.angular_velocity, Vec3::new(4.0, 5.0, 6.0));
        assert_eq!(p.radius, 0.4);
        assert!((p.mass() - 2.0).abs() < 1e-15);
        assert!((p.inertia() - 0.4 * 2.0 * 0.16).abs() < 1e-15);
        assert!((f.particles[1].mass() - 3.0).abs() < 1e-15);
    }

    #[test]
    fn diameter_column_and_density() {
        let text = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n\
                    ITEM: ATOMS id diameter x y z vx vy vz omegax omegay omegaz\n1 2 0 0 0 0 0 0 0 0 0\n";
        let f = &read_frames(text.as_bytes(), ReadOptions { default_diameter: 1.0, density: 3.0 }).unwrap()[0];
        assert_eq!(f.bounds.periodic, [false; 3]);
        assert_eq!(f.particles[0].radius, 1.0);
        // m = 3 · π · 8/6 = 4π.
        assert!((f.particles[0].mass() - 4.0 * std::f64::consts::PI).abs() < 1e-13);
    }

    fn error_of(text: &str) -> DumpError {
        read_frames(text.as_bytes(), ReadOptions::default()).unwrap_err()
    }

    /// Each malformed input with the line and the words its error must name.
    #[test]
    fn malformed_inputs_name_line_and_expectation() {
        let good_head = "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp ff\n0 1\n0 1\n0 1\n";
        let cols = "ITEM: ATOMS id x y z vx vy vz omegax omegay omegaz\n";
        let cases: Vec<(String, usize, &str)> = vec![
            ("hello\n".into(), 1, "ITEM: TIMESTEP"),
            ("ITEM: TIMESTEP\n-4\n".into(), 2, "time step number"),
            ("ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOM\n".into(), 3, "ITEM: NUMBER OF ATOMS"),
            ("ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\nx\n".into(), 4, "number of atoms"),
            ("ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS xy xz yz pp pp pp\n".into(), 5, "three"),
            ("ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp ff\n0 1\n2 1\n".into(), 7, "ylo yhi"),
            (format!("{good_head}ITEM: ATOMS id x y z vx vy vz omegax omegay\n"), 9, "`omegaz` column"),
            (format!("{good_head}{cols}1 0 0 0 0 0 0 0 0\n"), 10, "10 numbers"),
            (format!("{good_head}{cols}1 0 0 0 0 0 0 0 0 0 0\n"), 10, "10 numbers"),
            (format!("{good_head}{cols}1 0 0 0 a 0 0 0 0 0\n"), 10, "number in column 5"),
            (format!("{good_head}{cols}1 0 0 nan 0 0 0 0 0 0\n"), 10, "finite"),
            (format!("{good_head}{cols}1.5 0 0 0 0 0 0 0 0 0\n"), 10, "atom id"),
            (format!("{good_head}{cols}"), 10, "end of input"),
            (
                format!(
                    "{good_head}ITEM: ATOMS id radius x y z vx vy vz omegax omegay omegaz\n1 0 0 0 0 0 0 0 0 0 0\n"
                ),
                10,
                "positive radius",
            ),
            (
                "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n0 1\n0 1\n0 1\n".to_string()
                    + cols
                    + "1 0 0 0 0 0 0 0 0 0\n1 0 0 0 0 0 0 0 0 0\n",
                11,
                "unique atom id",
            ),
            ("ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n20000001\n".into(), 4, "at most 20000000"),
            (format!("{good_head}{cols}1 1e300 0 0 0 0 0 0 0 0\n"), 10, "atom 1 has x = 1e300, outside"),
            (format!("{good_head}{cols}1 0 0 -1.5 0 0 0 0 0 0\n"), 10, "has z = -1.5"),
            (format!("{good_head}{cols}1 0 2.01 0 0 0 0 0 0 0\n"), 10, "box length 1"),
            (format!("ITEM: TIMESTEP\n{}\n", "0".repeat(MAX_LINE_BYTES)), 2, "longer than 65536 bytes"),
        ];
        for (text, line, words) in cases {
            let e = error_of(&text);
            let message = e.to_string();
            assert!(message.starts_with(&format!("line {line}:")), "{text:?} gave {message}");
            assert!(message.contains(words), "{text:?} gave {message}");
        }
    }

    /// Atoms within one box length outside the bounds are read (LAMMPS's periodic images
    /// between re-neighbourings), and an unwrapped coordinate of a periodic axis anywhere.
    #[test]
    fn box_slack_and_unwrapped_coordinates() {
        let head = "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp ff\n0 2\n0 2\n0 2\n";
        let text = format!("{head}ITEM: ATOMS id x y z vx vy vz omegax omegay omegaz\n1 -2 4 0 0 0 0 0 0 0\n");
        assert_eq!(read_frames(text.as_bytes(), ReadOptions::default()).unwrap()[0].particles[0].position.x, -2.0);
        let text = format!("{head}ITEM: ATOMS id xu y zu vx vy vz omegax omegay omegaz\n1 1e6 1 1 0 0 0 0 0 0\n");
        assert_eq!(read_frames(text.as_bytes(), ReadOptions::default()).unwrap()[0].particles[0].position.x, 1e6);
        // zu of a fixed axis is checked like z.
        let text = format!("{head}ITEM: ATOMS id xu y zu vx vy vz omegax omegay omegaz\n1 1 1 1e6 0 0 0 0 0 0\n");
        assert!(matches!(error_of(&text), DumpError::OutsideBox { axis: 'z', line: 10, .. }));
    }

    /// A line without end (`/dev/zero`, a sparse file) is refused after [`MAX_LINE_BYTES`]
    /// without reading on (here 8 MiB of zeros stand for an endless source).
    #[test]
    fn endless_line_is_refused_early() {
        use std::io::Read;
        let zeros = io::BufReader::new(io::repeat(0).take(8 << 20));
        let mut reader = DumpReader::new(zeros, ReadOptions::default());
        assert!(matches!(reader.next(), Some(Err(DumpError::LineTooLong { line: 1, limit: MAX_LINE_BYTES }))));
        assert!(reader.next().is_none());
        // Exactly at the limit is still a line.
        let mut line = "ITEM: TIMESTEP".to_string();
        line.push_str(&" ".repeat(MAX_LINE_BYTES - line.len() - 1));
        line.push('\n');
        let e = read_frames(line.as_bytes(), ReadOptions::default()).unwrap_err();
        assert!(matches!(e, DumpError::UnexpectedEnd { line: 2, .. }), "{e}");
    }

    #[test]
    fn reader_stops_after_an_error_and_reports_io() {
        let mut reader = DumpReader::new("ITEM: NOPE\n".as_bytes(), ReadOptions::default());
        assert!(matches!(reader.next(), Some(Err(DumpError::Malformed { line: 1, .. }))));
        assert!(reader.next().is_none());
        let bytes: &[u8] = b"ITEM: TIMESTEP\n\xff\xfe\n";
        let e = read_frames(bytes, ReadOptions::default()).unwrap_err();
        assert!(matches!(e, DumpError::Io { line: 2, .. }), "{e}");
        assert!(read_frames("\n\n".as_bytes(), ReadOptions::default()).unwrap().is_empty());
    }

    mod no_panic {
        use super::*;
        use proptest::prelude::*;

        fn valid_dump() -> String {
            let mut buf = Vec::new();
            let bounds = DumpBox { lx: 4.0, ly: 4.0, periodic: [true, true], z_low: 0.0, z_high: 10.0 };
            write_frame(&mut buf, 3, &bounds, &sample_particles()).unwrap();
            write_frame(&mut buf, 4, &bounds, &sample_particles()).unwrap();
            String::from_utf8(buf).unwrap()
        }

        /// Cases per fuzz test: 256, or `DEM_FUZZ_CASES` (README records a long run).
        fn fuzz_cases() -> u32 {
            std::env::var("DEM_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(256)
        }

        proptest! {
            #![proptest_config(ProptestConfig { cases: fuzz_cases(), failure_persistence: None, ..ProptestConfig::default() })]

            #[test]
            fn random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
                let _ = read_frames(bytes.as_slice(), ReadOptions::default());
            }

            #[test]
            fn truncated(cut in 0usize..2000) {
                let text = valid_dump();
                let cut = cut.min(text.len());
                let result = read_frames(&text.as_bytes()[..cut], ReadOptions::default());
                // Cutting exactly at a frame boundary leaves valid input; otherwise an error.
                if let Ok(frames) = result {
                    prop_assert!(frames.len() <= 2);
                }
            }

            #[test]
            fn mutated(edits in proptest::collection::vec((0usize..2000, any::<u8>()), 1..8),
                       deletions in proptest::collection::vec(0usize..2000, 0..4)) {
                let mut bytes = valid_dump().into_bytes();
                for (at, byte) in edits {
                    let at = at % bytes.len();
                    bytes[at] = byte;
                }
                for at in deletions {
                    if !bytes.is_empty() {
                        let at = at % bytes.len();
                        bytes.remove(at);
                    }
                }
                let _ = read_frames(bytes.as_slice(), ReadOptions::default());
            }

            #[test]
            fn mutated_words(line in 0usize..30, word in "[-+a-zA-Z0-9.e ]{0,12}") {
                let text = valid_dump();
                let mut lines: Vec<String> = text.lines().map(String::from).collect();
                let line = line % lines.len();
                lines[line] = word;
                let _ = read_frames(lines.join("\n").as_bytes(), ReadOptions::default());
            }
        }
    }
}
