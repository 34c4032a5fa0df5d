//! The relaxed 2D lattice of each potential against the Cauchy–Born values of physics.md §5.2.

mod common;
use nanoindent_md::Eam;
use nanoindent_md::cauchy_born::lattice_properties;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn zjw04_lattice_matches_reference_values() {
    let p = lattice_properties(&Eam::load("builtin:Cu-zjw04").unwrap());
    eprintln!("{p:?}");
    assert!(rel(p.r0_a, 2.44793) < 1e-3);
    assert!(rel(p.energy_ev, -2.29145) < 1e-3);
    assert!(rel(p.c11, 5.17680) < 1e-3, "C11 {}", p.c11);
    assert!(rel(p.c12, 2.78109) < 1e-3, "C12 {}", p.c12);
    assert!(rel(p.c66, 1.19786) < 1e-3, "C66 {}", p.c66);
}

#[test]
fn cu_u3_lattice_matches_reference_values() {
    let p = lattice_properties(&Eam::load(&common::potential("Cu_u3.eam")).unwrap());
    eprintln!("{p:?}");
    assert!(rel(p.r0_a, 2.46052) < 1e-3);
    assert!(rel(p.energy_ev, -2.60972) < 1e-3);
    assert!(rel(p.c11, 4.00044) < 1e-3, "C11 {}", p.c11);
    assert!(rel(p.c12, 2.08996) < 1e-3, "C12 {}", p.c12);
    assert!(rel(p.c66, 0.95524) < 1e-3, "C66 {}", p.c66);
}

#[test]
fn mishin_lattice_matches_reference_values_and_is_isotropic() {
    let p = lattice_properties(&Eam::load(&common::potential("Cu_mishin1.eam.alloy")).unwrap());
    eprintln!("{p:?}");
    assert!(rel(p.r0_a, 2.46023) < 1e-3);
    assert!(rel(p.c11, 3.91075) < 1e-3, "C11 {}", p.c11);
    assert!(rel(p.c12, 1.83995) < 1e-3, "C12 {}", p.c12);
    assert!(rel(p.c66, 1.03540) < 1e-3, "C66 {}", p.c66);
    // in-plane isotropy of the triangular lattice
    assert!(rel(p.c66, 0.5 * (p.c11 - p.c12)) < 1e-3);
}

#[test]
fn the_cauchy_born_continuum_is_the_lattice_at_any_deformation() {
    use nanoindent_core::{Mat2, Sym2, Vec2};
    use nanoindent_md::cauchy_born::{CauchyBorn, energy_and_stress};
    let eam = Eam::load(nanoindent_md::eam::BUILTIN_ZJW04).unwrap();
    let lat = lattice_properties(&eam);
    let cb = CauchyBorn::new(&eam, lat.r0_a);
    // unstressed and without energy in the relaxed lattice
    let (e, s) = cb.energy_and_stress(Mat2::IDENTITY);
    assert!(e.abs() < 1e-14 && s.norm() < 1e-9, "{e} {s:?}");
    // the lattice sum of the reference routine at finite deformations (compression too)
    for f in [
        Mat2::from_cols(Vec2::new(0.95, 0.0), Vec2::new(0.03, 1.02)),
        Mat2::from_cols(Vec2::new(1.04, -0.02), Vec2::new(0.0, 0.97)),
        Mat2::from_cols(Vec2::new(0.9, 0.0), Vec2::new(0.0, 0.9)),
    ] {
        let (e_ref, _, s_ref) = energy_and_stress(&eam, lat.r0_a, f);
        let (e0, _, _) = energy_and_stress(&eam, lat.r0_a, Mat2::IDENTITY);
        let (e, s) = cb.energy_and_stress(f);
        assert!((e - (e_ref - e0) / lat.lattice().area_per_atom()).abs() < 1e-12, "energy at {f:?}");
        assert!((s - s_ref).norm() < 1e-11, "stress at {f:?}: {s:?} vs {s_ref:?}");
    }
    // at small strain: the linear constants C11, C12, C66
    let h = 1e-6;
    let (_, sx) = cb.energy_and_stress(Mat2::from_cols(Vec2::new(1.0 + h, 0.0), Vec2::Y));
    let (_, sxy) = cb.energy_and_stress(Mat2::from_cols(Vec2::X, Vec2::new(h, 1.0)));
    let lin = Sym2::new(lat.c11, lat.c12, 0.0) * h;
    assert!((sx - lin).norm() < 1e-5 * lat.c11 * h * 10.0, "{sx:?} vs {lin:?}");
    assert!((sxy.xy - lat.c66 * h).abs() < 1e-4 * lat.c66 * h, "{sxy:?}");
}
