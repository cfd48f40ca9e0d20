//! `replay identify --plot FILE.svg|FILE.png`: a static summary of an
//! identification for CI artifacts and READMEs (plotters). One row per log:
//! the logged position with the twin's prediction before and after and the
//! builder's model, the prediction errors, and the same for the angle when
//! the log has one.
//!
//! Text needs a TrueType font (plotters' ab_glyph backend draws glyphs
//! itself, for SVG too, to measure labels): `$CARTPOLE_FONT`, else the
//! first of [`FONT_CANDIDATES`] that exists.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use replay::ReplayError;
use replay::identify::{Case, FileFit, Identification};

/// Where a sans-serif TrueType font usually is (Debian/Ubuntu, Arch,
/// Fedora, macOS, Windows).
pub const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

const ROW_HEIGHT_PX: u32 = 260;
const PANEL_WIDTH_PX: u32 = 520;

const LOG: RGBColor = RGBColor(30, 30, 30);
const BEFORE: RGBColor = RGBColor(150, 150, 150);
const AFTER: RGBColor = RGBColor(220, 90, 20);
const BUILDER: RGBColor = RGBColor(40, 110, 220);

/// Registers the font once per process.
fn load_font() -> Result<(), ReplayError> {
    static LOADED: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    let r = LOADED.get_or_init(|| {
        let chosen: Option<PathBuf> = match std::env::var_os("CARTPOLE_FONT") {
            Some(p) => Some(PathBuf::from(p)),
            None => FONT_CANDIDATES.iter().map(PathBuf::from).find(|p| p.exists()),
        };
        let Some(path) = chosen else {
            return Err(format!("--plot needs a TrueType font for its labels: none of {} exists (install fonts-dejavu-core, or set CARTPOLE_FONT to a .ttf)", FONT_CANDIDATES.join(", ")));
        };
        let bytes = std::fs::read(&path).map_err(|e| format!("{}: cannot read the font: {e}", path.display()))?;
        // plotters keeps fonts for the process's life.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| format!("{}: not a TrueType font plotters can read", path.display()))
    });
    r.clone().map_err(ReplayError::Input)
}

/// Whether a plot can be written to `path` (its extension, a font), so a
/// long identification does not end in a refusal.
pub fn check_plot_path(path: &Path) -> Result<(), ReplayError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("svg") | Some("png")) {
        return Err(ReplayError::Input(format!("--plot {}: expected a file name ending in .svg or .png", path.display())));
    }
    load_font()
}

/// Writes the summary; the format follows the extension (.svg or .png).
pub fn write_identify_plot(path: &Path, cases: &[Case], r: &Identification) -> Result<(), ReplayError> {
    check_plot_path(path)?;
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let columns = if cases.iter().any(|c| c.trace.theta_rad.is_some()) { 4 } else { 2 };
    let size = (PANEL_WIDTH_PX * columns as u32, ROW_HEIGHT_PX * cases.len().max(1) as u32);
    let fail = |e: String| ReplayError::Input(format!("{}: cannot draw the plot: {e}", path.display()));
    if ext.as_deref() == Some("svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw(&root, cases, r, columns).map_err(fail)?;
        root.present().map_err(|e| fail(e.to_string()))?;
    } else {
        let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            draw(&root, cases, r, columns).map_err(fail)?;
            root.present().map_err(|e| fail(e.to_string()))?;
        }
        write_png(path, size, &rgb)?;
    }
    Ok(())
}

fn write_png(path: &Path, (w, h): (u32, u32), rgb: &[u8]) -> Result<(), ReplayError> {
    let file = std::fs::File::create(path).map_err(|e| ReplayError::io(path, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let fail = |e: png::EncodingError| ReplayError::Input(format!("{}: cannot write the PNG: {e}", path.display()));
    let mut writer = enc.write_header().map_err(fail)?;
    writer.write_image_data(rgb).map_err(fail)?;
    writer.finish().map_err(fail)
}

/// One panel's curves: (name, colour, points in panel units).
type Curves = Vec<(&'static str, RGBColor, Vec<Vec<(f64, f64)>>)>;

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, cases: &[Case], r: &Identification, columns: usize) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let rows = root.split_evenly((cases.len().max(1), columns));
    for (k, (c, f)) in cases.iter().zip(&r.files).enumerate() {
        let panels = panels_of(c, f);
        for (j, (title, curves)) in panels.into_iter().enumerate() {
            panel(&rows[k * columns + j], &title, curves)?;
        }
    }
    Ok(())
}

/// The pieces of a series with NaN between them, each as its own line.
fn runs(t: &[f64], v: impl Fn(usize) -> f64, scale: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for (i, &ti) in t.iter().enumerate() {
        let y = v(i);
        if y.is_finite() {
            cur.push((ti, y * scale));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn panels_of(c: &Case, f: &FileFit) -> Vec<(String, Curves)> {
    let t = &c.trace.t_s;
    let (b, a) = (&f.series_before, &f.series_after);
    let mm = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.2}", v * 1e3));
    let mut out = Vec::new();
    if c.trace.x_recorded {
        let mut curves: Curves = vec![("log", LOG, runs(t, |i| a.x_logged[i], 1e3)), ("before", BEFORE, runs(t, |i| b.x_true[i], 1e3)), ("after", AFTER, runs(t, |i| a.x_true[i], 1e3))];
        if f.builder.is_some() {
            curves.push(("builder", BUILDER, runs(t, |i| b.x_builder[i], 1e3)));
        }
        out.push((format!("{}: x [mm]", f.name), curves));
        let mut errors: Curves = vec![("before", BEFORE, runs(t, |i| b.x_true[i] - a.x_logged[i], 1e3)), ("after", AFTER, runs(t, |i| a.x_true[i] - a.x_logged[i], 1e3))];
        if f.builder.is_some() {
            errors.push(("builder", BUILDER, runs(t, |i| b.x_builder[i] - a.x_logged[i], 1e3)));
        }
        out.push((format!("x error [mm]: RMSE {} → {} (builder {})", mm(f.before.rmse_x), mm(f.after.rmse_x), mm(f.builder.and_then(|s| s.rmse_x))), errors));
    }
    if let Some(th) = &c.trace.theta_rad {
        let mut curves: Curves = vec![("log", LOG, runs(t, |i| th[i], 1e3)), ("before", BEFORE, runs(t, |i| b.theta_true[i], 1e3)), ("after", AFTER, runs(t, |i| a.theta_true[i], 1e3))];
        if f.builder.is_some() {
            curves.push(("builder", BUILDER, runs(t, |i| b.theta_builder[i], 1e3)));
        }
        out.push((format!("{}: θ [mrad]", f.name), curves));
        let mut errors: Curves = vec![("before", BEFORE, runs(t, |i| b.theta_true[i] - th[i], 1e3)), ("after", AFTER, runs(t, |i| a.theta_true[i] - th[i], 1e3))];
        if f.builder.is_some() {
            errors.push(("builder", BUILDER, runs(t, |i| b.theta_builder[i] - th[i], 1e3)));
        }
        out.push((format!("θ error [mrad]: RMSE {} → {} (builder {})", mm(f.before.rmse_theta), mm(f.after.rmse_theta), mm(f.builder.and_then(|s| s.rmse_theta))), errors));
    }
    out
}

fn panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, title: &str, curves: Curves) -> Result<(), String> {
    let pts = || curves.iter().flat_map(|(_, _, r)| r.iter().flatten());
    let (mut t0, mut t1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(t, y) in pts() {
        (t0, t1, y0, y1) = (t0.min(t), t1.max(t), y0.min(y), y1.max(y));
    }
    if !(t0.is_finite() && y0.is_finite()) {
        return Ok(());
    }
    let pad = ((y1 - y0) * 0.05).max(1e-6);
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 15))
        .margin(6)
        .x_label_area_size(28)
        .y_label_area_size(48)
        .build_cartesian_2d(t0..t1.max(t0 + 1e-6), (y0 - pad)..(y1 + pad))
        .map_err(e)?;
    chart.configure_mesh().x_desc("t [s]").light_line_style(WHITE.mix(0.0)).draw().map_err(e)?;
    for (name, colour, runs) in curves {
        let mut first = true;
        for run in runs {
            let s = chart.draw_series(LineSeries::new(run, colour.stroke_width(1))).map_err(e)?;
            if std::mem::take(&mut first) {
                s.label(name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
            }
        }
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK.mix(0.3)).draw().map_err(e)?;
    Ok(())
}
