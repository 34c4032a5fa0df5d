//! Snapshot pictures (PNG) of a model: continuum cells coloured by a stress component, atoms
//! coloured by a slip indicator, discrete dislocations as solid triangles, and the indenter's
//! outline — what the paper's Figs. 5, 11, 12 and 15 show, without other software.

use crate::plot::PlotError;
use plotters::prelude::*;
use std::path::Path;

/// What a snapshot shows, in one frame of lengths (Å).
pub struct Snapshot<'a> {
    /// Title line.
    pub title: &'a str,
    /// The window shown: x from, x to, y from, y to, Å.
    pub window: [f64; 4],
    /// Continuum cells: centre x, centre y, half-width (Å), value (e.g. σ_y, GPa).
    pub cells: &'a [[f64; 4]],
    /// Name and unit of the cells' value, for the colour key (e.g. "σ_y (GPa)").
    pub cell_label: &'a str,
    /// Atoms: x, y (Å), slip indicator (the centro-symmetry parameter / r0²).
    pub atoms: &'a [[f64; 3]],
    /// Nearest-neighbour distance, Å (sets the drawn atom size).
    pub r0_a: f64,
    /// Discrete dislocations: x, y (Å), sign (+1 or −1).
    pub dislocations: &'a [[f64; 3]],
    /// The indenter's outline (x, y), Å, or empty.
    pub indenter: &'a [(f64, f64)],
}

/// Picture width, pixels.
const WIDTH: u32 = 1100;

/// The colour of an atom with slip indicator `c` (CSP / r0²): the crystal pale, slipped rows and
/// stacking faults (≈ 0.5) orange to red, free surfaces (≳ 1.5) dark grey.
fn atom_colour(c: f64) -> RGBColor {
    if c < 0.1 {
        RGBColor(178, 196, 214)
    } else if c < 0.35 {
        RGBColor(253, 174, 97)
    } else if c < 1.5 {
        RGBColor(215, 48, 39)
    } else {
        RGBColor(90, 90, 90)
    }
}

/// A blue–white–red colour for `t` in [−1, 1].
fn diverging(t: f64) -> RGBColor {
    let t = t.clamp(-1.0, 1.0);
    let mix = |a: (f64, f64, f64), b: (f64, f64, f64), s: f64| {
        RGBColor((a.0 + (b.0 - a.0) * s) as u8, (a.1 + (b.1 - a.1) * s) as u8, (a.2 + (b.2 - a.2) * s) as u8)
    };
    let white = (247.0, 247.0, 247.0);
    if t < 0.0 { mix(white, (33.0, 102.0, 172.0), -t) } else { mix(white, (178.0, 24.0, 43.0), t) }
}

/// The colour scale of the cells: symmetric, to the 98th percentile of |value| (so that the
/// stress singularity under a sharp indenter does not wash out the rest).
fn cell_scale(cells: &[[f64; 4]]) -> f64 {
    let mut a: Vec<f64> = cells.iter().map(|c| c[3].abs()).filter(|v| v.is_finite()).collect();
    if a.is_empty() {
        return 1.0;
    }
    a.sort_by(f64::total_cmp);
    a[((a.len() - 1) as f64 * 0.98) as usize].max(1e-12)
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, s: &Snapshot) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let [x0, x1, y0, y1] = s.window;
    let scale = cell_scale(s.cells);
    let key = if s.cells.is_empty() {
        "atoms: pale crystal, orange/red slipped, grey surface".to_string()
    } else {
        format!("{}: blue −{scale:.2} … red +{scale:.2}; atoms red where slipped; ▲ dislocations", s.cell_label)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{}  —  {key}", s.title), ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (Å)")
        .y_desc("y (Å)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    let inside = |x: f64, y: f64, pad: f64| x >= x0 - pad && x <= x1 + pad && y >= y0 - pad && y <= y1 + pad;
    chart
        .draw_series(s.cells.iter().filter(|c| inside(c[0], c[1], c[2])).map(|c| {
            // a little larger than the domain, so that rounding to pixels leaves no gaps
            let h = 1.08 * c[2];
            Rectangle::new([(c[0] - h, c[1] - h), (c[0] + h, c[1] + h)], diverging(c[3] / scale).filled())
        }))
        .map_err(e)?;
    // atoms: a disc of about half the spacing, at least one pixel
    let px_per_a = f64::from(WIDTH) / (x1 - x0).max(1e-9);
    let radius = ((0.42 * s.r0_a * px_per_a).round() as i32).max(1);
    chart
        .draw_series(
            s.atoms
                .iter()
                .filter(|a| inside(a[0], a[1], 0.0))
                .map(|a| Circle::new((a[0], a[1]), radius, atom_colour(a[2]).filled())),
        )
        .map_err(e)?;
    if !s.indenter.is_empty() {
        chart.draw_series(LineSeries::new(s.indenter.iter().copied(), BLACK.stroke_width(2))).map_err(e)?;
    }
    chart
        .draw_series(s.dislocations.iter().filter(|d| inside(d[0], d[1], 0.0)).map(|d| {
            let (x, y) = (d[0], d[1]);
            let size = 7;
            let tip = if d[2] >= 0.0 { -size } else { size };
            EmptyElement::at((x, y)) + Polygon::new(vec![(0, tip), (-size, -tip / 2), (size, -tip / 2)], BLACK.filled())
        }))
        .map_err(e)?;
    root.present().map_err(e)
}

/// Writes the snapshot `s` as a PNG at `path` (the height follows the window's aspect ratio).
pub fn write_png(path: &Path, s: &Snapshot) -> Result<(), PlotError> {
    crate::plot::register_font();
    let [x0, x1, y0, y1] = s.window;
    let height = ((f64::from(WIDTH) * (y1 - y0) / (x1 - x0).max(1e-9)) as u32).clamp(200, 2200) + 70;
    let tmp = path.with_extension("tmp.png");
    let err = |m: String| PlotError { file: path.display().to_string(), message: m };
    draw(BitMapBackend::new(&tmp, (WIDTH + 70, height)).into_drawing_area(), s).map_err(err)?;
    std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_follow_the_indicator_and_the_sign() {
        assert_eq!(atom_colour(0.0), RGBColor(178, 196, 214));
        assert_eq!(atom_colour(0.5), RGBColor(215, 48, 39));
        assert_eq!(atom_colour(3.0), RGBColor(90, 90, 90));
        assert_eq!(diverging(0.0), RGBColor(247, 247, 247));
        assert!(diverging(1.0).0 > diverging(1.0).2, "positive is red");
        assert!(diverging(-1.0).2 > diverging(-1.0).0, "negative is blue");
        let cells: Vec<[f64; 4]> = (0..100).map(|k| [0.0, 0.0, 1.0, k as f64]).collect();
        assert_eq!(cell_scale(&cells), 97.0);
    }

    #[test]
    fn a_snapshot_is_a_png_of_the_window_shape() {
        let dir = std::env::temp_dir().join(format!("snap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.png");
        let atoms: Vec<[f64; 3]> = (0..400).map(|k| [(k % 20) as f64 * 2.5, (k / 20) as f64 * 2.2, 0.0]).collect();
        let cells = [[-20.0, 10.0, 5.0, -1.0], [70.0, 10.0, 5.0, 1.0]];
        let s = Snapshot {
            title: "test",
            window: [-30.0, 80.0, -5.0, 50.0],
            cells: &cells,
            cell_label: "σ_y (GPa)",
            atoms: &atoms,
            r0_a: 2.5,
            dislocations: &[[60.0, 20.0, 1.0], [60.0, 30.0, -1.0]],
            indenter: &[(10.0, 60.0), (20.0, 45.0), (30.0, 60.0)],
        };
        write_png(&p, &s).unwrap();
        let b = std::fs::read(&p).unwrap();
        assert_eq!(&b[1..4], b"PNG");
        // IHDR: width and height, big-endian, at bytes 16..24
        let w = u32::from_be_bytes(b[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(b[20..24].try_into().unwrap());
        assert_eq!(w, WIDTH + 70);
        assert_eq!(h, (f64::from(WIDTH) * 55.0 / 110.0) as u32 + 70);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
