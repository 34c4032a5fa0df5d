//! The Zhou–Johnson–Wadley (2004) analytic EAM for Cu (PRB 69:144113), tabulated the way LAMMPS's
//! setfl generator tabulates it, so that `builtin:Cu-zjw04` needs no file and a LAMMPS run on the
//! written table (`nanoindent potential --write`) sees the very same numbers.
//!
//! f(r) = f_e e^{−β(r/r_e−1)} / (1 + (r/r_e−λ)^20)
//! φ(r) = A e^{−α(r/r_e−1)} / (1 + (r/r_e−κ)^20) − B e^{−β(r/r_e−1)} / (1 + (r/r_e−λ)^20)
//! F(ρ) = Σ F_ni (ρ/ρ_n − 1)^i (ρ < ρ_n = 0.85 ρ_e); Σ F_i (ρ/ρ_e − 1)^i (ρ_n ≤ ρ < ρ_0 = 1.15 ρ_e);
//!        F_e [1 − η ln(ρ/ρ_s)] (ρ/ρ_s)^η (ρ ≥ ρ_0); F(0) = 0.
//! Grids: 2000 points in r on [0, r_c] with r_c = (√10/2)·√2·r_e (values below 0.5 Å taken at 0.5 Å),
//! 2000 points in ρ on [0, max(max f, 2ρ_e, 100)]; r·φ(r) tabulated.

use super::setfl::{SetflData, SetflElement};

/// Cu parameters of ZJW04.
struct Params {
    re: f64,
    fe: f64,
    rhoe: f64,
    rhos: f64,
    alpha: f64,
    beta: f64,
    a: f64,
    b: f64,
    kappa: f64,
    lambda: f64,
    fn_: [f64; 4],
    f: [f64; 4],
    eta: f64,
    f_e: f64,
}

const CU: Params = Params {
    re: 2.556162,
    fe: 1.554485,
    rhoe: 21.175871,
    rhos: 21.175395,
    alpha: 8.127620,
    beta: 4.334731,
    a: 0.396620,
    b: 0.548085,
    kappa: 0.308782,
    lambda: 0.756515,
    fn_: [-2.170269, -0.263788, 1.088878, -0.817603],
    f: [-2.19, 0.0, 0.561830, -2.100595],
    eta: 0.310490,
    f_e: -2.186568,
};

/// Atomic mass of Cu used by ZJW04, amu.
pub const MASS_AMU: f64 = 63.546;

/// Number of grid points in r and in ρ.
const N: usize = 2000;

/// Electron density contribution f(r) of the analytic form.
pub fn density(r: f64) -> f64 {
    let p = &CU;
    p.fe * (-p.beta * (r / p.re - 1.0)).exp() / (1.0 + (r / p.re - p.lambda).powi(20))
}

/// Pair energy φ(r) of the analytic form, eV.
pub fn pair(r: f64) -> f64 {
    let p = &CU;
    let rep = p.a * (-p.alpha * (r / p.re - 1.0)).exp() / (1.0 + (r / p.re - p.kappa).powi(20));
    let att = p.b * (-p.beta * (r / p.re - 1.0)).exp() / (1.0 + (r / p.re - p.lambda).powi(20));
    rep - att
}

/// Embedding energy F(ρ) of the analytic form, eV.
pub fn embedding(rho: f64) -> f64 {
    let p = &CU;
    let rho_n = 0.85 * p.rhoe;
    let rho_0 = 1.15 * p.rhoe;
    let poly = |c: &[f64; 4], x: f64| c[0] + c[1] * x + c[2] * x * x + c[3] * x * x * x;
    if rho == 0.0 {
        0.0
    } else if rho < rho_n {
        poly(&p.fn_, rho / rho_n - 1.0)
    } else if rho < rho_0 {
        poly(&p.f, rho / p.rhoe - 1.0)
    } else {
        let x = rho / p.rhos;
        p.f_e * (1.0 - p.eta * x.ln()) * x.powf(p.eta)
    }
}

/// Cutoff of the tabulation, Å: (√10/2)·a with a = √2·r_e (the 5th FCC shell).
pub fn cutoff_a() -> f64 {
    10f64.sqrt() / 2.0 * (2f64.sqrt() * CU.re)
}

/// The built-in potential as setfl data.
pub fn setfl() -> SetflData {
    let rc = cutoff_a();
    let dr = rc / (N - 1) as f64;
    let r: Vec<f64> = (0..N).map(|k| if k == N - 1 { rc } else { k as f64 * dr }).map(|r| r.max(0.5)).collect();
    let rhor: Vec<f64> = r.iter().map(|&r| density(r)).collect();
    let z2r: Vec<f64> = r.iter().map(|&r| r * pair(r)).collect();
    let fmax = rhor.iter().cloned().fold(f64::MIN, f64::max);
    let rhomax = fmax.max(2.0 * CU.rhoe).max(100.0);
    let drho = rhomax / (N - 1) as f64;
    let frho: Vec<f64> = (0..N).map(|k| if k == N - 1 { rhomax } else { k as f64 * drho }).map(embedding).collect();
    SetflData {
        comments: [
            "Cu, Zhou-Johnson-Wadley 2004 (PRB 69, 144113), analytic form tabulated by nanoindent (builtin:Cu-zjw04)"
                .into(),
            "X. W. Zhou, R. A. Johnson, H. N. G. Wadley, Phys. Rev. B 69, 144113 (2004)".into(),
            "2000 points in r and rho; r < 0.5 A taken at 0.5 A; rc = 5th fcc shell".into(),
        ],
        drho,
        dr,
        cutoff_a: rc,
        elements: vec![SetflElement {
            name: "Cu".into(),
            atomic_number: 29,
            mass_amu: MASS_AMU,
            lattice_constant_a: 2f64.sqrt() * CU.re,
            lattice_type: "fcc".into(),
            frho,
            rhor,
        }],
        z2r: vec![z2r],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedding_is_continuous_at_its_branch_points() {
        let rho_n = 0.85 * CU.rhoe;
        let rho_0 = 1.15 * CU.rhoe;
        for &x in &[rho_n, rho_0] {
            let jump = embedding(x * (1.0 + 1e-12)) - embedding(x * (1.0 - 1e-12));
            assert!(jump.abs() < 2e-5, "jump {jump} at {x}");
        }
        // the FCC equilibrium density gives the published cohesive-energy scale, F(ρ_e) = F_0
        assert!((embedding(CU.rhoe) - (-2.19)).abs() < 1e-12);
    }

    #[test]
    fn pair_vanishes_and_density_is_small_at_the_cutoff() {
        let rc = cutoff_a();
        assert!((rc - 5.71575).abs() < 1e-4);
        assert!(density(rc).abs() < 1e-5 && pair(rc).abs() < 1e-5);
    }

    #[test]
    fn tables_have_the_generator_grids() {
        let s = setfl();
        assert_eq!(s.elements[0].frho.len(), 2000);
        assert_eq!(s.z2r[0].len(), 2000);
        assert!((s.drho * 1999.0 - 100.0).abs() < 1e-12);
        assert_eq!(s.elements[0].frho[0], 0.0);
    }
}
