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
