//! VTK XML unstructured grids of points (`.vtu`) and their time series (`.pvd`), which ParaView
//! opens; written as ASCII so that they can be read and diffed.

use std::fmt::Write as _;
use std::path::Path;

/// A per-point field: name, number of components (1, 2 or 3) and values (components interleaved).
pub struct Field<'a> {
    /// Name shown in ParaView.
    pub name: &'a str,
    /// Components per point.
    pub components: usize,
    /// Values, `components` per point.
    pub values: &'a [f64],
}

/// The text of a `.vtu` file with `points` (x, y; z = 0) as vertices and the given fields.
pub fn vtu_text(points: &[[f64; 2]], fields: &[Field]) -> String {
    let n = points.len();
    let mut s = String::with_capacity(64 * n * (1 + fields.len()));
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(s, "<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">");
    let _ = writeln!(s, "<UnstructuredGrid><Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">");
    let _ = writeln!(s, "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">");
    for p in points {
        let _ = writeln!(s, "{} {} 0", p[0], p[1]);
    }
    let _ = writeln!(s, "</DataArray></Points>");
    let _ = writeln!(s, "<Cells><DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">");
    for k in 0..n {
        let _ = write!(s, "{k} ");
    }
    let _ = writeln!(s, "\n</DataArray><DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">");
    for k in 1..=n {
        let _ = write!(s, "{k} ");
    }
    let _ = writeln!(s, "\n</DataArray><DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">");
    for _ in 0..n {
        s.push_str("1 ");
    }
    let _ = writeln!(s, "\n</DataArray></Cells>");
    let _ = writeln!(s, "<PointData>");
    for f in fields {
        let _ = writeln!(
            s,
            "<DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"ascii\">",
            f.name, f.components
        );
        for chunk in f.values.chunks(f.components) {
            let line: Vec<String> = chunk.iter().map(|v| format!("{v}")).collect();
            let _ = writeln!(s, "{}", line.join(" "));
        }
        let _ = writeln!(s, "</DataArray>");
    }
    let _ = writeln!(s, "</PointData></Piece></UnstructuredGrid></VTKFile>");
    s
}

/// A `.pvd` collection of (time, file name) pairs.
pub fn pvd_text(frames: &[(f64, String)]) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n");
    for (t, f) in frames {
        let _ = writeln!(s, "<DataSet timestep=\"{t}\" part=\"0\" file=\"{f}\"/>");
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}

/// Writes a `.vtu` atomically.
pub fn write_vtu(path: &Path, points: &[[f64; 2]], fields: &[Field]) -> std::io::Result<()> {
    crate::write_atomic(path, vtu_text(points, fields).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vtu_has_points_cells_and_fields() {
        let t = vtu_text(
            &[[0.0, 1.0], [2.0, 3.0]],
            &[Field { name: "velocity", components: 2, values: &[1.0, 2.0, 3.0, 4.0] }],
        );
        assert!(t.contains("NumberOfPoints=\"2\""));
        assert!(t.contains("Name=\"velocity\" NumberOfComponents=\"2\""));
        assert!(t.contains("2 3 0"));
        assert!(t.contains("3 4\n"));
        let p = pvd_text(&[(0.0, "points_0.vtu".into()), (1.5, "points_1.vtu".into())]);
        assert!(p.contains("timestep=\"1.5\"") && p.contains("points_1.vtu"));
    }
}
