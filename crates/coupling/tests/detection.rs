//! The detection band: silent under elastic strain and thermal noise, and it finds an edge
//! dislocation of every slip system and sign with the right system and sign, only where the
//! slipped part of its plane crosses the band.

use nanoindent_core::lattice::TriangularLattice;
use nanoindent_core::rng::Stream;
use nanoindent_core::{Mat2, Vec2};
use nanoindent_coupling::detection::{DetectionBand, slip_direction};
use nanoindent_dd::field::Isotropic;

const R0: f64 = 2.448;

/// A 60 × 52 block of sites and the band: a ring of atoms four to seven rows in from the edge
/// of the block, like the band a few lattice spacings inside the MD region.
fn crystal() -> (Vec<Vec2>, DetectionBand) {
    let lat = TriangularLattice::new(R0);
    let x = lat.block(60, 52);
    let (lo, hi) = x.iter().fold((Vec2::splat(f64::MAX), Vec2::splat(f64::MIN)), |(a, b), p| (a.min(*p), b.max(*p)));
    let depth = |p: Vec2| (p.x - lo.x).min(hi.x - p.x).min(p.y - lo.y).min(hi.y - p.y);
    let members: Vec<usize> = (0..x.len()).filter(|&k| (4.0 * R0..7.0 * R0).contains(&depth(x[k]))).collect();
    let band = DetectionBand::new(&x, &members, R0, 0.3);
    (x, band)
}

#[test]
fn the_band_is_a_closed_ring_of_triangles() {
    let (x, band) = crystal();
    // every triangle is an equilateral nearest-neighbour triangle and the ring goes all round
    assert!(band.triangles.len() > 400, "{} triangles", band.triangles.len());
    for t in &band.triangles {
        for (a, b) in [(0, 1), (1, 2), (2, 0)] {
            let r = (x[t.atoms[a]] - x[t.atoms[b]]).length();
            assert!((r - R0).abs() < 1e-9);
        }
    }
    let c = x.iter().fold(Vec2::ZERO, |s, p| s + *p) / x.len() as f64;
    let mut quadrants = [0; 4];
    for t in &band.triangles {
        let d = t.centroid - c;
        quadrants[(d.x > 0.0) as usize + 2 * (d.y > 0.0) as usize] += 1;
    }
    assert!(quadrants.iter().all(|&q| q > 50), "{quadrants:?}");
}

#[test]
fn homogeneous_elastic_strain_up_to_8_percent_is_not_a_dislocation() {
    let (x, band) = crystal();
    let mut worst: f64 = 0.0;
    for k in 0..24 {
        let a = (15.0 * k as f64).to_radians();
        let n = Vec2::new(a.cos(), a.sin());
        let t = n.perp();
        for amount in [-0.08, 0.08] {
            // uniaxial along n, shear in (n, t), and biaxial, with a rotation on top
            let nn = Mat2::from_cols(n * n.x, n * n.y);
            let nt = Mat2::from_cols(n * t.x, n * t.y);
            let rot = Mat2::from_angle(0.3 * a);
            for f in [
                Mat2::IDENTITY + nn * amount,
                Mat2::IDENTITY + nt * amount,
                Mat2::IDENTITY * (1.0 + amount),
                rot * (Mat2::IDENTITY + nn * amount),
            ] {
                let y: Vec<Vec2> = x.iter().map(|p| f * *p).collect();
                let found = band.detect(&y);
                assert!(found.is_empty(), "F = {f:?}: {} detections", found.len());
                for t in &band.triangles {
                    let e = band.strain(t, &y);
                    worst = worst.max((e.xx * e.xx + e.yy * e.yy + 2.0 * e.xy * e.xy).sqrt());
                }
            }
        }
    }
    assert!(worst > 0.08, "the strains tried reach {worst}");
}

#[test]
fn thermal_noise_is_not_a_dislocation() {
    // uncorrelated Gaussian displacements of 0.15 Å rms per component: more than twice the
    // 300 K vibration amplitude of Cu (about 0.07 Å) and without the correlation of
    // neighbouring atoms that makes real thermal strains smaller still; 50 samples
    let (x, band) = crystal();
    for sample in 0..50u64 {
        let y: Vec<Vec2> = x
            .iter()
            .enumerate()
            .map(|(k, p)| *p + Vec2::from(Stream::new(sample, k as u64).normal_pair()) * 0.15)
            .collect();
        assert!(band.detect(&y).is_empty(), "sample {sample}");
    }
}

/// Positions of the crystal with an edge dislocation of system `slip`, sign `sign` (b = sign r0
/// s) at `core` that has glided there along `dir` from `origin` (where its partner of opposite
/// sign stays, as if the pair had nucleated there): the plane is slipped between the two.
fn with_dislocation(x: &[Vec2], slip: usize, sign: f64, core: Vec2, origin: Vec2, dir: Vec2) -> Vec<Vec2> {
    let medium = Isotropic { mu: 3.0, nu: 0.33, core_radius_a: 0.5 * R0, reference_radius_a: 1e4 };
    let b = sign * R0 * slip_direction(slip).dot(dir);
    x.iter().map(|p| *p + medium.displacement(core, dir, b, *p) - medium.displacement(origin, dir, b, *p)).collect()
}

#[test]
fn an_edge_dislocation_past_the_band_is_found_with_its_system_and_sign() {
    let (x, band) = crystal();
    let c = x.iter().fold(Vec2::ZERO, |s, p| s + *p) / x.len() as f64;
    for slip in 0..3 {
        let s = slip_direction(slip);
        for sign in [1.0, -1.0] {
            for dir in [s, -s] {
                // a plane through the crystal's centre, half a plane spacing off a lattice row
                // (cores sit between planes); the core just beyond the band, the cut back through
                // the band to the centre and on
                let m = s.perp();
                let through = c + m * (0.25 * 3f64.sqrt() * R0);
                let (lo, hi) =
                    x.iter().fold((Vec2::splat(f64::MAX), Vec2::splat(f64::MIN)), |(a, b), p| (a.min(*p), b.max(*p)));
                // distance from the centre to the block's edge along dir
                let axis = |d: f64, from: f64, lo: f64, hi: f64| {
                    if d > 1e-9 {
                        (hi - from) / d
                    } else if d < -1e-9 {
                        (lo - from) / d
                    } else {
                        f64::MAX
                    }
                };
                let reach = |d: Vec2| axis(d.x, through.x, lo.x, hi.x).min(axis(d.y, through.y, lo.y, hi.y));
                let core = through + dir * (reach(dir) - 2.5 * R0);
                let y = with_dislocation(&x, slip, sign, core, through, dir);
                let found = band.detect(&y);
                assert!(!found.is_empty(), "slip {slip} sign {sign} dir {dir}: not found");
                for f in &found {
                    assert_eq!(f.slip, slip, "slip {slip} sign {sign} dir {dir}: found {f:?}");
                    // only where the cut crosses the band: on the plane, between the centre and
                    // the core
                    let r = f.centroid - through;
                    assert!(r.dot(m).abs() < R0, "{f:?} off the plane");
                    assert!(r.dot(dir) > 0.0, "{f:?} on the unslipped side");
                    // the discrete dislocation that continues it outwards is the one inserted
                    let (k, sgn, cut) = f.continued(dir);
                    let b_inserted = sign * s;
                    let b_continued = sgn * slip_direction(k);
                    assert!((b_inserted - b_continued).length() < 1e-12, "{f:?}: sign {sgn}");
                    assert_eq!(cut, if s.dot(dir) > 0.0 { 1.0 } else { -1.0 });
                }
                // accepted, the slip is not found again
                let mut band = band.clone();
                for f in &found {
                    band.accept(f);
                }
                assert!(band.detect(&y).is_empty(), "slip {slip} sign {sign}: found again after accept");
            }
        }
    }
}
