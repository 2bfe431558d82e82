//! Figures written as PNG and SVG: line and marker series on linear or logarithmic x axes.
//!
//! A [`Figure`] is plain data (title, axis labels, ranges, [`Series`], labelled vertical
//! reference lines); [`write_figure`] draws it twice, to `<path>.png` (a bitmap for quick
//! viewing) and `<path>.svg` (vector, for papers), each written through a temporary file in
//! the same directory and renamed into place, so a figure file is complete or absent.
//!
//! Text is drawn with a TrueType font read from disk at run time (no C libraries are needed
//! to build): `$DEM_FONT` if set, else the first of [`FONT_CANDIDATES`] that exists. Without
//! one, drawing fails with [`PlotError::NoFont`]; `apt-get install fonts-dejavu-core` (Debian,
//! Ubuntu) provides the first candidate. [`check_font`] tells early, before a long run.
//!
//! Coordinates are in whatever units the caller's data use; the axis labels should name them.
//! Points with a non-finite coordinate (or, on a logarithmic x axis, `x <= 0`) are skipped
//! and break a line into pieces; parts of a series outside the axis ranges are clipped.
//!
//! ```
//! use dem_analysis::plot::{write_figure, Figure, Series};
//!
//! let figure = Figure {
//!     title: "Tangential restitution".into(),
//!     x_label: "X = 2 cot(γ) / (1 + e_n)".into(),
//!     y_label: "β".into(),
//!     log_x: true,
//!     series: vec![
//!         Series::line("theory", vec![(0.1, 0.9), (1.0, 0.2), (10.0, -0.8)]),
//!         Series::markers("simulation", vec![(0.2, 0.8), (2.0, -0.1), (f64::NAN, 0.0)]).with_color(1),
//!     ],
//!     vertical_lines: vec![(1.5, "sliding onset".into())],
//!     ..Figure::default()
//! };
//! let dir = std::env::temp_dir().join(format!("dem-plot-doctest-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! match write_figure(&figure, &dir.join("beta_vs_x")) {
//!     Ok((png, svg)) => assert!(png.exists() && svg.exists()),
//!     // A machine without any TrueType font: nothing was written.
//!     Err(dem_analysis::plot::PlotError::NoFont { .. }) => {}
//!     Err(e) => panic!("{e}"),
//! }
//! std::fs::remove_dir_all(&dir).unwrap();
//! ```

use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ffi::OsString;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

/// Default image size in pixels (width, height), for the PNG and the SVG's nominal size.
pub const DEFAULT_SIZE: (u32, u32) = (900, 650);

/// Environment variable naming a TrueType/OpenType font file to draw text with.
pub const FONT_ENV: &str = "DEM_FONT";

/// Font files tried, in order, when [`FONT_ENV`] is not set.
pub const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/liberation2/LiberationSans-Regular.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/usr/share/fonts/noto/NotoSans-Regular.ttf",
    "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
    "/usr/local/share/fonts/DejaVuSans.ttf",
    "/Library/Fonts/Arial.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Largest coordinate magnitude the axes cover (data beyond it is clipped): keeps spans and
/// pixel arithmetic finite.
const MAX_MAGNITUDE: f64 = 1e300;

/// The family name the font is registered under; SVG text elements name it, so a viewer
/// substitutes its own sans-serif font.
const FONT_FAMILY: &str = "sans-serif";

/// Errors from drawing or writing a figure. Nothing is left behind when one is returned.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No usable font file was found for the figure's text.
    #[error(
        "no TrueType font found to draw figure text (searched {}); install one with \
         `apt-get install fonts-dejavu-core` or set {FONT_ENV} to a .ttf file",
        display_paths(searched)
    )]
    NoFont {
        /// The paths tried, in order.
        searched: Vec<PathBuf>,
    },
    /// The font named by [`FONT_ENV`] could not be read or parsed.
    #[error("font {} (from {FONT_ENV}) is unusable: {reason}", path.display())]
    BadFont {
        /// The file named by the variable.
        path: PathBuf,
        /// Why it could not be used.
        reason: String,
    },
    /// An explicit axis range that cannot be drawn.
    #[error("invalid {axis} range [{low}, {high}]: {reason}")]
    InvalidRange {
        /// `"x"` or `"y"`.
        axis: &'static str,
        /// Lower end as given.
        low: f64,
        /// Upper end as given.
        high: f64,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// An image size that cannot hold a chart.
    #[error("invalid figure size {0}x{1} pixels (each side must be 200 to 10000)")]
    InvalidSize(u32, u32),
    /// The plotting library failed while drawing or encoding.
    #[error("drawing {}: {message}", path.display())]
    Draw {
        /// The output file being produced.
        path: PathBuf,
        /// The library's message.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

fn display_paths(paths: &[PathBuf]) -> String {
    paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
}

/// How a [`Series`] is drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SeriesKind {
    /// A solid line through the points in the given order.
    #[default]
    Line,
    /// A dashed line through the points in the given order (e.g. a theory curve).
    DashedLine,
    /// A filled circle at each point, no line (e.g. simulation results).
    Markers,
    /// A solid line with a circle at each point.
    LineAndMarkers,
}

/// One data set of a [`Figure`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Legend entry; an empty label leaves the series out of the legend.
    pub label: String,
    /// `(x, y)` in the figure's axis units, drawn in this order. Non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Line, dashed line, markers, or both.
    pub kind: SeriesKind,
    /// Colour: index into a fixed ten-colour palette (Tableau 10), taken modulo 10, so the same
    /// index gives the same colour in every figure.
    pub color_index: usize,
}

impl Series {
    /// A series of `kind` with colour 0.
    pub fn new(label: impl Into<String>, kind: SeriesKind, points: Vec<(f64, f64)>) -> Self {
        Self { label: label.into(), points, kind, color_index: 0 }
    }

    /// A solid line.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, SeriesKind::Line, points)
    }

    /// A dashed line.
    pub fn dashed(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, SeriesKind::DashedLine, points)
    }

    /// Markers only.
    pub fn markers(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, SeriesKind::Markers, points)
    }

    /// The same series with palette colour `color_index`.
    pub fn with_color(mut self, color_index: usize) -> Self {
        self.color_index = color_index;
        self
    }
}

/// Where the legend box sits inside the plotting area.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LegendPosition {
    /// Top right corner.
    #[default]
    UpperRight,
    /// Top left corner.
    UpperLeft,
    /// Bottom right corner.
    LowerRight,
    /// Bottom left corner.
    LowerLeft,
    /// No legend.
    Hidden,
}

/// A two-dimensional figure: what [`write_figure`] draws.
///
/// Build it with struct-update syntax from [`Figure::default`] (900 × 650 pixels, linear axes,
/// ranges from the data).
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Caption above the chart; empty for none.
    pub title: String,
    /// x-axis description, including units (e.g. `"X (dimensionless)"`).
    pub x_label: String,
    /// y-axis description, including units.
    pub y_label: String,
    /// Logarithmic (base 10) x axis. Points with `x <= 0` are then skipped.
    pub log_x: bool,
    /// x-axis range `(low, high)`, `low < high` (both `> 0` when `log_x`); `None`: the data's
    /// extent (points and vertical lines) plus a 5 % margin (in log space when `log_x`).
    pub x_range: Option<(f64, f64)>,
    /// y-axis range `(low, high)`, `low < high`; `None`: the extent of the points inside the
    /// x range plus a 5 % margin.
    pub y_range: Option<(f64, f64)>,
    /// The data sets, drawn in order (later ones on top).
    pub series: Vec<Series>,
    /// Dashed grey vertical reference lines at `x`, each with a text label at its top
    /// (empty for none). Lines outside the x range are not drawn.
    pub vertical_lines: Vec<(f64, String)>,
    /// Legend placement.
    pub legend: LegendPosition,
    /// Image size in pixels (width, height); 200 to 10000 each.
    pub size: (u32, u32),
}

impl Default for Figure {
    fn default() -> Self {
        Self {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            log_x: false,
            x_range: None,
            y_range: None,
            series: Vec::new(),
            vertical_lines: Vec::new(),
            legend: LegendPosition::default(),
            size: DEFAULT_SIZE,
        }
    }
}

/// Draws `figure` to `<path_without_extension>.png` and `<path_without_extension>.svg`
/// (the extensions are appended, so `out/psi.v2` gives `out/psi.v2.png`), replacing old files.
///
/// Both images are rendered to temporary files in the target directory first and renamed into
/// place only when both are complete; on error neither is changed and no temporary file is
/// left. The directory must exist. Returns the PNG and SVG paths.
pub fn write_figure(figure: &Figure, path_without_extension: &Path) -> Result<(PathBuf, PathBuf), PlotError> {
    let (w, h) = figure.size;
    if !(200..=10_000).contains(&w) || !(200..=10_000).contains(&h) {
        return Err(PlotError::InvalidSize(w, h));
    }
    let frame = Frame::of(figure)?;
    check_font()?;

    let png = with_suffix(path_without_extension, ".png");
    let svg = with_suffix(path_without_extension, ".svg");
    let png_tmp = temp_path(&png);
    let svg_tmp = temp_path(&svg);
    let result = render_png(figure, &frame, &png, &png_tmp)
        .and_then(|()| render_svg(figure, &frame, &svg, &svg_tmp))
        .and_then(|()| std::fs::rename(&png_tmp, &png).map_err(io_err(&png)))
        .and_then(|()| std::fs::rename(&svg_tmp, &svg).map_err(io_err(&svg)));
    if result.is_err() {
        // Either may not exist; the error that matters is the first one.
        let _ = std::fs::remove_file(&png_tmp);
        let _ = std::fs::remove_file(&svg_tmp);
    }
    result.map(|()| (png, svg))
}

/// Finds and registers the font for figure text (once per process) and returns its path.
///
/// [`write_figure`] calls it; call it before a long computation to report a missing font
/// before anything is computed or written.
pub fn check_font() -> Result<PathBuf, PlotError> {
    static FONT: OnceLock<Result<PathBuf, FontProblem>> = OnceLock::new();
    match FONT.get_or_init(load_font) {
        Ok(path) => Ok(path.clone()),
        Err(FontProblem::NotFound(searched)) => Err(PlotError::NoFont { searched: searched.clone() }),
        Err(FontProblem::Bad(path, reason)) => Err(PlotError::BadFont { path: path.clone(), reason: reason.clone() }),
    }
}

#[derive(Debug)]
enum FontProblem {
    NotFound(Vec<PathBuf>),
    Bad(PathBuf, String),
}

fn load_font() -> Result<PathBuf, FontProblem> {
    // An explicit choice is used or reported, never silently replaced by a system font.
    if let Some(path) = std::env::var_os(FONT_ENV).filter(|v| !v.is_empty()) {
        let path = PathBuf::from(path);
        return register(&path).map(|()| path.clone()).map_err(|reason| FontProblem::Bad(path, reason));
    }
    let mut searched = Vec::new();
    for candidate in FONT_CANDIDATES {
        let path = PathBuf::from(candidate);
        if path.is_file() && register(&path).is_ok() {
            return Ok(path);
        }
        searched.push(path);
    }
    Err(FontProblem::NotFound(searched))
}

fn register(path: &Path) -> Result<(), String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    // plotters keeps `&'static` font data; this runs at most a few times per process.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, bytes)
        .map_err(|_| "not a TrueType/OpenType font".to_string())
}

fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut name = OsString::from(path.as_os_str());
    name.push(suffix);
    PathBuf::from(name)
}

/// `dir/.name.<pid>-<n>.tmp.<ext>`: unique per process and call, and ending in the real
/// extension because the PNG encoder picks the format from it.
fn temp_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let ext = path.extension().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{stem}.{}-{n}.tmp.{ext}", std::process::id()))
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> PlotError + '_ {
    move |source| PlotError::Io { path: path.to_path_buf(), source }
}

fn render_png(figure: &Figure, frame: &Frame, target: &Path, tmp: &Path) -> Result<(), PlotError> {
    {
        let root = BitMapBackend::new(tmp, figure.size).into_drawing_area();
        draw(&root, figure, frame).map_err(|message| PlotError::Draw { path: target.to_path_buf(), message })?;
        // The backend is dropped here; it already wrote the file in `present`.
    }
    File::open(tmp).and_then(|f| f.sync_all()).map_err(io_err(tmp))
}

fn render_svg(figure: &Figure, frame: &Frame, target: &Path, tmp: &Path) -> Result<(), PlotError> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, figure.size).into_drawing_area();
        draw(&root, figure, frame).map_err(|message| PlotError::Draw { path: target.to_path_buf(), message })?;
    }
    let write = || -> std::io::Result<()> {
        use std::io::Write;
        let mut f = File::create(tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()
    };
    write().map_err(io_err(tmp))
}

/// The resolved axis ranges.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Frame {
    x: (f64, f64),
    y: (f64, f64),
    log_x: bool,
}

impl Frame {
    fn of(figure: &Figure) -> Result<Self, PlotError> {
        let log_x = figure.log_x;
        let usable_x = |x: f64| x.is_finite() && (!log_x || x > 0.0);
        let points = || figure.series.iter().flat_map(|s| s.points.iter().copied());

        let x = match figure.x_range {
            Some(r) => checked("x", r, log_x)?,
            None => {
                let xs = points()
                    .filter(|&(x, y)| usable_x(x) && y.is_finite())
                    .map(|(x, _)| x)
                    .chain(figure.vertical_lines.iter().map(|&(x, _)| x).filter(|&x| usable_x(x)));
                padded(bounds(xs), log_x)
            }
        };
        let y = match figure.y_range {
            Some(r) => checked("y", r, false)?,
            None => {
                let ys = points().filter(|&(px, py)| usable_x(px) && py.is_finite() && within(px, x)).map(|(_, y)| y);
                padded(bounds(ys), false)
            }
        };
        Ok(Self { x, y, log_x })
    }

    /// Maps a data x to the axis's linear scale (log10 on a log axis).
    fn tx(&self, x: f64) -> f64 {
        if self.log_x { x.log10() } else { x }
    }

    fn untx(&self, t: f64) -> f64 {
        if self.log_x { 10f64.powf(t) } else { t }
    }

    fn usable(&self, (x, y): (f64, f64)) -> bool {
        x.is_finite() && y.is_finite() && (!self.log_x || x > 0.0)
    }

    fn contains(&self, (x, y): (f64, f64)) -> bool {
        within(x, self.x) && within(y, self.y)
    }

    /// Fraction of the way along the x axis, 0 at the left edge and 1 at the right.
    fn x_fraction(&self, x: f64) -> f64 {
        (self.tx(x) - self.tx(self.x.0)) / (self.tx(self.x.1) - self.tx(self.x.0))
    }

    /// The drawable pieces of a polyline: unusable points break it, and each segment is clipped
    /// to the frame (in axis-linear coordinates, so clipped log-axis lines stay straight).
    fn clip_polyline(&self, points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
        let (t0, t1) = (self.tx(self.x.0), self.tx(self.x.1));
        let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut current: Vec<(f64, f64)> = Vec::new();
        let mut prev: Option<(f64, f64)> = None;
        for &p in points {
            if !self.usable(p) {
                prev = None;
                continue;
            }
            // Clamped so that segment arithmetic stays finite; the frame lies well inside.
            let q = (self.tx(p.0).clamp(-MAX_MAGNITUDE, MAX_MAGNITUDE), p.1.clamp(-MAX_MAGNITUDE, MAX_MAGNITUDE));
            if let Some(a) = prev {
                match clip_segment(a, q, (t0, t1), self.y) {
                    Some((s, e)) => {
                        if current.last() != Some(&s) {
                            flush(&mut pieces, &mut current);
                            current.push(s);
                        }
                        current.push(e);
                        if e != q {
                            flush(&mut pieces, &mut current);
                        }
                    }
                    None => flush(&mut pieces, &mut current),
                }
            } else if self.contains(p) {
                // A single isolated point inside the frame starts a piece (drawn if it gets a
                // neighbour); segments push their own start otherwise.
                flush(&mut pieces, &mut current);
                current.push(q);
            }
            prev = Some(q);
        }
        flush(&mut pieces, &mut current);
        pieces
            .into_iter()
            .filter(|piece| piece.len() >= 2)
            .map(|piece| piece.into_iter().map(|(t, y)| (self.untx(t), y)).collect())
            .collect()
    }
}

fn flush(pieces: &mut Vec<Vec<(f64, f64)>>, current: &mut Vec<(f64, f64)>) {
    if !current.is_empty() {
        pieces.push(std::mem::take(current));
    }
}

fn within(v: f64, (lo, hi): (f64, f64)) -> bool {
    v >= lo && v <= hi
}

fn checked(axis: &'static str, (low, high): (f64, f64), log: bool) -> Result<(f64, f64), PlotError> {
    let fail = |reason| Err(PlotError::InvalidRange { axis, low, high, reason });
    if !low.is_finite() || !high.is_finite() {
        fail("both ends must be finite")
    } else if low >= high {
        fail("low must be below high")
    } else if low.abs() > MAX_MAGNITUDE || high.abs() > MAX_MAGNITUDE {
        fail("magnitudes above 1e300 are not supported")
    } else if log && low <= 0.0 {
        fail("a logarithmic axis needs low > 0")
    } else if log && low < 1.0 / MAX_MAGNITUDE {
        fail("a logarithmic axis needs low >= 1e-300")
    } else {
        Ok((low, high))
    }
}

fn bounds(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Data bounds widened by 5 % of their span (a default span where there is none), within
/// ±[`MAX_MAGNITUDE`] (`[1e-300, 1e300]` on a log axis).
fn padded(bounds: Option<(f64, f64)>, log: bool) -> (f64, f64) {
    let Some((lo, hi)) = bounds else {
        return if log { (1.0, 10.0) } else { (0.0, 1.0) };
    };
    let limit = if log { MAX_MAGNITUDE.log10() } else { MAX_MAGNITUDE };
    let clamp = |v: f64| v.clamp(-limit, limit);
    let (lo, hi) = if log { (clamp(lo.log10()), clamp(hi.log10())) } else { (clamp(lo), clamp(hi)) };
    let span = hi - lo;
    let pad = if span > 1e-12 * lo.abs().max(hi.abs()) && span.is_finite() {
        0.05 * span
    } else if log {
        0.5
    } else if lo == 0.0 {
        1.0
    } else {
        0.1 * lo.abs()
    };
    let (a, b) = (clamp(lo - pad), clamp(hi + pad));
    if log { (10f64.powf(a), 10f64.powf(b)) } else { (a, b) }
}

/// Liang–Barsky clipping of the segment `a`–`b` to the rectangle `[x0, x1] × [y0, y1]`.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t_in, mut t_out) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - x0), (dx, x1 - a.0), (-dy, a.1 - y0), (dy, y1 - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t_in = t_in.max(r);
            } else {
                t_out = t_out.min(r);
            }
        }
    }
    if t_in > t_out || !t_in.is_finite() || !t_out.is_finite() {
        return None;
    }
    let at = |t: f64| {
        if t == 0.0 {
            a
        } else if t == 1.0 {
            b
        } else {
            (a.0 + t * dx, a.1 + t * dy)
        }
    };
    Some((at(t_in), at(t_out)))
}

/// Tableau 10.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

const REFERENCE_GREY: RGBColor = RGBColor(90, 90, 90);
const TITLE_PX: u32 = 26;
const AXIS_DESC_PX: u32 = 20;
const TICK_PX: u32 = 16;
const LEGEND_PX: u32 = 16;
const ANNOTATION_PX: u32 = 15;
const LINE_WIDTH: u32 = 2;
const MARKER_RADIUS: i32 = 4;

/// Whether a linear axis over `range` labels its ticks in scientific notation: when its
/// largest magnitude is at least 1e5 or below 1e-3, so all labels of an axis share one style.
fn scientific_axis((lo, hi): (f64, f64)) -> bool {
    let scale = lo.abs().max(hi.abs());
    !(1e-3..1e5).contains(&scale)
}

/// Tick label text on a linear axis: see [`scientific_axis`].
fn fmt_linear_tick(v: f64, scientific: bool) -> String {
    if v == 0.0 || !scientific { fmt_decimal(v) } else { fmt_scientific(v) }
}

/// Tick label text on a log axis, chosen per value: plain decimals for moderate
/// magnitudes (0.01, 1, 100), otherwise `1e-7` style.
fn fmt_tick(v: f64) -> String {
    if (1e-3..1e5).contains(&v.abs()) || v == 0.0 { fmt_decimal(v) } else { fmt_scientific(v) }
}

/// Up to six decimals, trailing zeros trimmed; magnitudes below 1e-6 print as 0.
fn fmt_decimal(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.') } else { &s };
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// Three significant decimals at most: `1.5e-7`, `2e5`.
fn fmt_scientific(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let s = format!("{v:.3e}");
    let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
    let mantissa = if mantissa.contains('.') { mantissa.trim_end_matches('0').trim_end_matches('.') } else { mantissa };
    format!("{mantissa}e{exponent}")
}

/// Labelled (bold) and unlabelled (light) tick positions for a log axis over `[lo, hi]`:
/// decades when at least two fit, else 1-2-5 or 1…9 multiples, else five log-spaced values.
fn log_ticks((lo, hi): (f64, f64)) -> (Vec<f64>, Vec<f64>) {
    let (l0, l1) = (lo.log10(), hi.log10());
    let first = l0.floor() as i32;
    let last = l1.ceil() as i32;
    let inside = |v: &f64| *v >= lo * (1.0 - 1e-12) && *v <= hi * (1.0 + 1e-12);
    let multiples = |ms: &[f64]| -> Vec<f64> {
        (first..=last).flat_map(|k| ms.iter().map(move |m| m * 10f64.powi(k))).filter(inside).collect()
    };
    let decades = multiples(&[1.0]);
    if decades.len() >= 2 {
        let step = decades.len().div_ceil(8);
        let bold: Vec<f64> =
            (first..=last).filter(|k| k.rem_euclid(step as i32) == 0).map(|k| 10f64.powi(k)).filter(inside).collect();
        let bold = if bold.len() >= 2 { bold } else { decades };
        let light = if step == 1 { multiples(&[2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]) } else { decades_light(&bold) };
        return (bold, light);
    }
    let one_two_five = multiples(&[1.0, 2.0, 5.0]);
    if one_two_five.len() >= 3 {
        return (one_two_five, multiples(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]));
    }
    let all = multiples(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    if all.len() >= 3 {
        return (all, Vec::new());
    }
    let bold = (0..5)
        .map(|i| {
            let v = 10f64.powf(l0 + (l1 - l0) * (0.1 + 0.2 * f64::from(i)));
            let scale = 10f64.powi(v.log10().floor() as i32 - 2);
            (v / scale).round() * scale
        })
        .collect();
    (bold, Vec::new())
}

/// On a long log axis with thinned labels, the unlabelled decades get light grid lines.
fn decades_light(bold: &[f64]) -> Vec<f64> {
    match (bold.first(), bold.last()) {
        (Some(&a), Some(&b)) => {
            let (ka, kb) = (a.log10().round() as i32, b.log10().round() as i32);
            (ka..=kb).map(|k| 10f64.powi(k)).filter(|v| !bold.contains(v)).collect()
        }
        _ => Vec::new(),
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, figure: &Figure, frame: &Frame) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    root.fill(&WHITE).map_err(e)?;

    // Room for the y tick labels: the widest of the labels plotters will draw (≈ its choice).
    let tick_style: TextStyle = (FONT_FAMILY, TICK_PX).into();
    let y_coord: RangedCoordf64 = (frame.y.0..frame.y.1).into();
    let mut widest = 0;
    let y_scientific = scientific_axis(frame.y);
    for v in y_coord.key_points(10) {
        widest = widest.max(root.estimate_text_size(&fmt_linear_tick(v, y_scientific), &tick_style).map_err(e)?.0);
    }
    let y_area = widest + 18 + if figure.y_label.is_empty() { 0 } else { AXIS_DESC_PX + 12 };
    let x_area = TICK_PX + 18 + if figure.x_label.is_empty() { 0 } else { AXIS_DESC_PX + 14 };

    let mut builder = ChartBuilder::on(root);
    builder.margin_top(15).margin_bottom(10).margin_left(15).margin_right(30);
    builder.x_label_area_size(x_area).y_label_area_size(y_area);
    if !figure.title.is_empty() {
        builder.caption(&figure.title, (FONT_FAMILY, TITLE_PX));
    }
    if frame.log_x {
        let (bold, light) = log_ticks(frame.x);
        let x_spec = (frame.x.0..frame.x.1).log_scale().with_key_points(bold).with_light_points(light);
        let chart = builder.build_cartesian_2d(x_spec, frame.y.0..frame.y.1).map_err(e)?;
        draw_contents(chart, figure, frame)?;
    } else {
        let chart = builder.build_cartesian_2d(frame.x.0..frame.x.1, frame.y.0..frame.y.1).map_err(e)?;
        draw_contents(chart, figure, frame)?;
    }
    root.present().map_err(e)
}

fn draw_contents<'a, DB, X>(
    mut chart: ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
    figure: &Figure,
    frame: &Frame,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let (x_scientific, y_scientific) = (scientific_axis(frame.x), scientific_axis(frame.y));
    let x_format = |v: &f64| if frame.log_x { fmt_tick(*v) } else { fmt_linear_tick(*v, x_scientific) };
    let y_format = |v: &f64| fmt_linear_tick(*v, y_scientific);
    chart
        .configure_mesh()
        .x_desc(figure.x_label.as_str())
        .y_desc(figure.y_label.as_str())
        .axis_desc_style((FONT_FAMILY, AXIS_DESC_PX))
        .label_style((FONT_FAMILY, TICK_PX))
        .x_label_formatter(&x_format)
        .y_label_formatter(&y_format)
        .x_labels(10)
        .y_labels(10)
        .max_light_lines(4)
        .bold_line_style(RGBColor(205, 205, 205))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()
        .map_err(e)?;

    let (y_lo, y_hi) = frame.y;
    let grey = REFERENCE_GREY;
    for (x, label) in &figure.vertical_lines {
        let x = *x;
        if !frame.usable((x, y_lo)) || !within(x, frame.x) {
            continue;
        }
        chart
            .draw_series(DashedLineSeries::new(vec![(x, y_lo), (x, y_hi)], 8, 5, grey.stroke_width(LINE_WIDTH)))
            .map_err(e)?;
        if !label.is_empty() {
            // Text beside the line's top end, on the side with room.
            let right_side = frame.x_fraction(x) > 0.7;
            let (h, dx) = if right_side { (HPos::Right, -6) } else { (HPos::Left, 6) };
            let style =
                TextStyle::from((FONT_FAMILY, ANNOTATION_PX).into_font()).color(&grey).pos(Pos::new(h, VPos::Top));
            let text = EmptyElement::at((x, y_hi)) + Text::new(label.clone(), (dx, 6), style);
            chart.draw_series(std::iter::once(text)).map_err(e)?;
        }
    }

    let mut labelled = 0;
    for series in &figure.series {
        let color = PALETTE[series.color_index % PALETTE.len()];
        let line = color.stroke_width(LINE_WIDTH);
        let kind = series.kind;
        if matches!(kind, SeriesKind::Line | SeriesKind::DashedLine | SeriesKind::LineAndMarkers) {
            for piece in frame.clip_polyline(&series.points) {
                if kind == SeriesKind::DashedLine {
                    chart.draw_series(DashedLineSeries::new(piece, 10, 6, line)).map_err(e)?;
                } else {
                    chart.draw_series(LineSeries::new(piece, line)).map_err(e)?;
                }
            }
        }
        if matches!(kind, SeriesKind::Markers | SeriesKind::LineAndMarkers) {
            let inside = series.points.iter().copied().filter(|&p| frame.usable(p) && frame.contains(p));
            chart.draw_series(inside.map(|p| Circle::new(p, MARKER_RADIUS, color.filled()))).map_err(e)?;
        }
        if !series.label.is_empty() {
            labelled += 1;
            // An empty series carries the legend entry, so a series with no drawable point
            // still appears in the legend.
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(e)?
                .label(series.label.as_str())
                .legend(move |p| {
                    // One element type for every kind: unused parts are transparent.
                    let (segments, marker) = legend_shape(kind);
                    let none = ShapeStyle { color: TRANSPARENT, filled: false, stroke_width: 0 };
                    let segment =
                        |(a, b): (i32, i32)| PathElement::new(vec![(a, 0), (b, 0)], if a < b { line } else { none });
                    EmptyElement::at(p)
                        + segment(segments[0])
                        + segment(segments[1])
                        + segment(segments[2])
                        + Circle::new((13, 0), MARKER_RADIUS, if marker { color.filled() } else { none })
                });
        }
    }

    let position = match figure.legend {
        LegendPosition::UpperRight => SeriesLabelPosition::UpperRight,
        LegendPosition::UpperLeft => SeriesLabelPosition::UpperLeft,
        LegendPosition::LowerRight => SeriesLabelPosition::LowerRight,
        LegendPosition::LowerLeft => SeriesLabelPosition::LowerLeft,
        LegendPosition::Hidden => return Ok(()),
    };
    if labelled > 0 {
        chart
            .configure_series_labels()
            .position(position)
            .margin(10)
            .legend_area_size(34)
            .label_font((FONT_FAMILY, LEGEND_PX))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .draw()
            .map_err(e)?;
    }
    Ok(())
}

/// The legend sample, 26 pixels wide: three line segments `(from, to)` along the middle
/// (`from == to`: none) and whether to draw a marker at its centre.
fn legend_shape(kind: SeriesKind) -> ([(i32, i32); 3], bool) {
    match kind {
        SeriesKind::Line => ([(0, 26), (0, 0), (0, 0)], false),
        SeriesKind::DashedLine => ([(0, 7), (10, 16), (19, 26)], false),
        SeriesKind::Markers => ([(0, 0), (0, 0), (0, 0)], true),
        SeriesKind::LineAndMarkers => ([(0, 26), (0, 0), (0, 0)], true),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh directory under the system temp dir, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> Self {
            static N: AtomicU64 = AtomicU64::new(0);
            let n = N.fetch_add(1, Ordering::Relaxed);
            let dir = std::env::temp_dir().join(format!("dem-plot-{tag}-{}-{n}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            Self(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// Width and height from a PNG's IHDR chunk, after checking the signature.
    fn png_size(bytes: &[u8]) -> (u32, u32) {
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR", "first chunk is IHDR");
        let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
        (be(16), be(20))
    }

    fn sample_figure() -> Figure {
        let theory: Vec<(f64, f64)> =
            (0..=60).map(|i| 10f64.powf(-2.0 + 4.0 * f64::from(i) / 60.0)).map(|x| (x, (1.0 - x).tanh())).collect();
        let sim = vec![(0.02, 0.95), (0.3, 0.6), (1.0, 0.05), (4.0, -0.9), (40.0, -1.0)];
        Figure {
            title: "beta vs X (test)".into(),
            x_label: "X = ψ₁ (dimensionless)".into(),
            y_label: "β".into(),
            log_x: true,
            series: vec![
                Series::dashed("theory <& quoted>", theory),
                Series::markers("simulation", sim).with_color(1),
                Series::new("line+markers", SeriesKind::LineAndMarkers, vec![(0.05, -0.5), (0.5, -0.2), (5.0, 0.3)])
                    .with_color(2),
            ],
            vertical_lines: vec![(1.0, "X = 1".into()), (50.0, "right side".into())],
            ..Figure::default()
        }
    }

    #[test]
    fn writes_png_and_svg() {
        let dir = TempDir::new("basic");
        let figure = sample_figure();
        let (png, svg) = write_figure(&figure, &dir.0.join("beta_vs_x")).unwrap();
        assert_eq!(png, dir.0.join("beta_vs_x.png"));
        assert_eq!(svg, dir.0.join("beta_vs_x.svg"));
        assert_eq!(png_size(&std::fs::read(&png).unwrap()), DEFAULT_SIZE);
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "{}", &text[..80.min(text.len())]);
        for needle in ["beta vs X (test)", "theory &lt;&amp; quoted&gt;", "simulation", "line+markers", "X = 1", "β"] {
            assert!(text.contains(needle), "SVG lacks {needle:?}");
        }
        // Only the two figures: no temporary files left.
        assert_eq!(std::fs::read_dir(&dir.0).unwrap().count(), 2);
        if let Ok(keep) = std::env::var("DEM_PLOT_KEEP") {
            std::fs::copy(&png, Path::new(&keep).join("plot_test.png")).unwrap();
            std::fs::copy(&svg, Path::new(&keep).join("plot_test.svg")).unwrap();
        }
    }

    #[test]
    fn degenerate_data_still_writes() {
        let dir = TempDir::new("degenerate");
        let figure = Figure {
            title: "degenerate".into(),
            series: vec![
                Series::line("nan", vec![(f64::NAN, 1.0), (0.0, f64::INFINITY), (1.0, 2.0), (f64::NAN, f64::NAN)]),
                Series::markers("empty", Vec::new()),
                Series::line("", vec![(2.0, 2.0)]),
            ],
            vertical_lines: vec![(f64::NAN, "nan line".into())],
            size: (400, 300),
            ..Figure::default()
        };
        let (png, svg) = write_figure(&figure, &dir.0.join("odd.v2")).unwrap();
        assert!(png.ends_with("odd.v2.png"));
        assert_eq!(png_size(&std::fs::read(&png).unwrap()), (400, 300));
        assert!(std::fs::read_to_string(&svg).unwrap().contains("empty"));

        // Nothing usable at all, on a log axis with only non-positive x.
        let empty = Figure {
            log_x: true,
            series: vec![Series::line("neg", vec![(-1.0, 1.0), (0.0, 2.0)]), Series::default()],
            ..Figure::default()
        };
        write_figure(&empty, &dir.0.join("empty")).unwrap();
        // Explicit ranges clip lines and markers that extend far beyond them.
        let clipped = Figure {
            x_range: Some((0.0, 1.0)),
            y_range: Some((0.0, 1.0)),
            series: vec![Series::new(
                "big",
                SeriesKind::LineAndMarkers,
                vec![(-1e300, -1e300), (0.5, 0.5), (1e300, 0.2)],
            )],
            ..Figure::default()
        };
        write_figure(&clipped, &dir.0.join("clipped")).unwrap();
    }

    #[test]
    fn bad_input_is_reported_and_writes_nothing() {
        let dir = TempDir::new("bad");
        let target = dir.0.join("f");
        let log_from_zero = Figure { log_x: true, x_range: Some((0.0, 10.0)), ..Figure::default() };
        assert!(matches!(write_figure(&log_from_zero, &target), Err(PlotError::InvalidRange { axis: "x", .. })));
        let reversed = Figure { y_range: Some((1.0, 1.0)), ..Figure::default() };
        assert!(matches!(write_figure(&reversed, &target), Err(PlotError::InvalidRange { axis: "y", .. })));
        let tiny = Figure { size: (10, 10), ..Figure::default() };
        assert!(matches!(write_figure(&tiny, &target), Err(PlotError::InvalidSize(10, 10))));
        let missing_dir = write_figure(&Figure::default(), &dir.0.join("no/such/dir/f"));
        assert!(matches!(missing_dir, Err(PlotError::Draw { .. } | PlotError::Io { .. })), "{missing_dir:?}");
        assert_eq!(std::fs::read_dir(&dir.0).unwrap().count(), 0);
    }

    #[test]
    fn no_font_error_names_the_search_and_the_fix() {
        let err = PlotError::NoFont { searched: FONT_CANDIDATES.iter().map(PathBuf::from).collect() };
        let msg = err.to_string();
        assert!(msg.contains("DejaVuSans.ttf") && msg.contains("fonts-dejavu-core") && msg.contains(FONT_ENV), "{msg}");
    }

    #[test]
    fn ranges_ticks_and_clipping() {
        assert_eq!(padded(Some((0.0, 10.0)), false), (-0.5, 10.5));
        assert_eq!(padded(Some((3.0, 3.0)), false), (2.7, 3.3));
        assert_eq!(padded(None, true), (1.0, 10.0));
        let (lo, hi) = padded(Some((1.0, 100.0)), true);
        assert!((lo.log10() + 0.1).abs() < 1e-12 && (hi.log10() - 2.1).abs() < 1e-12);

        let (bold, _) = log_ticks((0.008, 120.0));
        assert_eq!(bold.len(), 5, "{bold:?}");
        let (bold, _) = log_ticks((2.0, 8.0));
        assert!(bold.len() >= 3 && bold.iter().all(|v| (2.0..=8.0).contains(v)), "{bold:?}");
        let (bold, _) = log_ticks((2.1, 2.3));
        assert_eq!(bold.len(), 5, "{bold:?}");
        let (bold, light) = log_ticks((1e-30, 1e30));
        assert!(bold.len() <= 9 && !light.is_empty(), "{bold:?}");

        assert_eq!(fmt_tick(0.30000000000000004), "0.3");
        assert_eq!(fmt_tick(-2.0), "-2");
        assert_eq!(fmt_tick(1.5e-7), "1.5e-7");
        assert_eq!(fmt_tick(1e6), "1e6");
        assert_eq!(fmt_tick(20000.0), "20000");
        assert_eq!(fmt_linear_tick(20000.0, scientific_axis((0.0, 1e5))), "2e4");
        assert_eq!(fmt_linear_tick(0.0, true), "0");
        assert_eq!(fmt_linear_tick(-0.25, scientific_axis((-1.0, 1.0))), "-0.25");

        let frame = Frame { x: (0.0, 1.0), y: (0.0, 1.0), log_x: false };
        let pieces =
            frame.clip_polyline(&[(-1.0, 0.5), (0.5, 0.5), (2.0, 0.5), (f64::NAN, 0.0), (0.2, 0.2), (0.4, 0.4)]);
        assert_eq!(pieces, vec![vec![(0.0, 0.5), (0.5, 0.5), (1.0, 0.5)], vec![(0.2, 0.2), (0.4, 0.4)]]);
        assert!(frame.clip_polyline(&[(2.0, 2.0), (3.0, 3.0)]).is_empty());
    }
}
