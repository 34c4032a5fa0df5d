//! Rigid indenter shapes: penetration depth and outward normal of a point.
//!
//! A shape is placed by its tip, the lowest point of the indenter; the indenter moves along −y
//! into a surface whose normal is +y. For a point inside the indenter, [`Shape::penetration`]
//! returns the distance d > 0 to the nearest point of the indenter surface and the unit normal n
//! pointing out of the indenter there: moving the point by d·n puts it on the surface.

use crate::Vec2;

/// An indenter shape.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Shape {
    /// A cylinder (a disc in 2D) of radius `radius_a` (Å).
    Cylinder {
        /// Radius, Å.
        radius_a: f64,
    },
    /// A wedge of included angle `included_angle_deg` with its apex rounded by `tip_radius_a`
    /// (0: a sharp apex).
    Wedge {
        /// Included angle between the two faces, degrees (120 in the paper).
        included_angle_deg: f64,
        /// Radius of the rounded apex, Å (0 for a sharp wedge).
        tip_radius_a: f64,
    },
}

impl Shape {
    /// Penetration (d, n) of point `p` into the indenter whose tip is at `tip`, or `None` if the
    /// point is outside.
    #[inline]
    pub fn penetration(&self, tip: Vec2, p: Vec2) -> Option<(f64, Vec2)> {
        match *self {
            Shape::Cylinder { radius_a } => {
                let c = tip + Vec2::new(0.0, radius_a);
                let q = p - c;
                let r2 = q.length_squared();
                if r2 >= radius_a * radius_a {
                    return None;
                }
                let r = r2.sqrt();
                let n = if r > 0.0 { q / r } else { Vec2::new(0.0, -1.0) };
                Some((radius_a - r, n))
            }
            Shape::Wedge { included_angle_deg, tip_radius_a } => {
                let alpha = 0.5 * included_angle_deg.to_radians(); // face angle from the axis
                let (sa, ca) = alpha.sin_cos();
                // the sharp apex lies below the rounded tip by ρ/sin α − ρ
                let rho = tip_radius_a;
                let apex = tip - Vec2::new(0.0, rho / sa - rho);
                let q = p - apex;
                // outward normals of the right and left faces
                let n_r = Vec2::new(ca, -sa);
                let n_l = Vec2::new(-ca, -sa);
                let (s_r, s_l) = (q.dot(n_r), q.dot(n_l));
                if s_r >= 0.0 || s_l >= 0.0 {
                    return None;
                }
                if rho > 0.0 {
                    // below the tangent points the surface is the circle of the rounded tip
                    let c = apex + Vec2::new(0.0, rho / sa);
                    let u = p - c;
                    let beta = std::f64::consts::FRAC_PI_2 - alpha; // half-angle of the arc
                    let down = -u.y;
                    if down > 0.0 && down >= u.length() * beta.cos() {
                        let r = u.length();
                        if r >= rho {
                            return None;
                        }
                        let n = if r > 0.0 { u / r } else { Vec2::new(0.0, -1.0) };
                        return Some((rho - r, n));
                    }
                }
                if s_r > s_l { Some((-s_r, n_r)) } else { Some((-s_l, n_l)) }
            }
        }
    }

    /// Height of the indenter surface above its tip at horizontal offset `dx` (Å), for drawing.
    pub fn profile(&self, dx: f64) -> Option<f64> {
        match *self {
            Shape::Cylinder { radius_a } => {
                (dx.abs() <= radius_a).then(|| radius_a - (radius_a * radius_a - dx * dx).sqrt())
            }
            Shape::Wedge { included_angle_deg, tip_radius_a: rho } => {
                let alpha = 0.5 * included_angle_deg.to_radians();
                let (sa, ca) = alpha.sin_cos();
                let x_t = rho * ca; // horizontal offset of the tangent points
                if dx.abs() <= x_t {
                    Some(rho - (rho * rho - dx * dx).sqrt())
                } else {
                    let h_t = rho - (rho * rho - x_t * x_t).sqrt();
                    Some(h_t + (dx.abs() - x_t) * ca / sa)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_pushes_radially() {
        let s = Shape::Cylinder { radius_a: 10.0 };
        let tip = Vec2::new(0.0, 0.0);
        let (d, n) = s.penetration(tip, Vec2::new(0.0, -0.0 + 0.5)).unwrap();
        assert!((d - 0.5).abs() < 1e-12 && (n - Vec2::new(0.0, -1.0)).length() < 1e-12);
        let p = Vec2::new(6.0, 2.5); // centre (0,10): distance √(36+56.25)
        let (d, n) = s.penetration(tip, p).unwrap();
        let q = p + n * d;
        assert!(((q - Vec2::new(0.0, 10.0)).length() - 10.0).abs() < 1e-12);
        assert!(s.penetration(tip, Vec2::new(0.0, -0.1)).is_none());
    }

    #[test]
    fn sharp_wedge_pushes_along_the_nearer_face() {
        let s = Shape::Wedge { included_angle_deg: 120.0, tip_radius_a: 0.0 };
        let tip = Vec2::ZERO;
        // a point right of the axis, above the right face (30° from horizontal)
        let p = Vec2::new(2.0, 2.0);
        let (d, n) = s.penetration(tip, p).unwrap();
        assert!((n - Vec2::new(0.5, -(3f64.sqrt()) / 2.0)).length() < 1e-12);
        let q = p + n * d;
        assert!((q.y - q.x * (30f64.to_radians()).tan()).abs() < 1e-12, "ends on the face");
        assert!(s.penetration(tip, Vec2::new(2.0, 1.0)).is_none(), "below the face");
        // symmetric on the left
        let (d2, n2) = s.penetration(tip, Vec2::new(-2.0, 2.0)).unwrap();
        assert!((d2 - d).abs() < 1e-12 && (n2.x + n.x).abs() < 1e-12);
    }

    #[test]
    fn rounded_wedge_is_smooth_and_tangent_to_its_faces() {
        let s = Shape::Wedge { included_angle_deg: 120.0, tip_radius_a: 5.0 };
        let tip = Vec2::ZERO;
        // on the axis just above the tip: circle region, normal straight down
        let (d, n) = s.penetration(tip, Vec2::new(0.0, 0.3)).unwrap();
        assert!((d - 0.3).abs() < 1e-12 && (n - Vec2::new(0.0, -1.0)).length() < 1e-12);
        // the profile is continuous at the tangent point
        let xt = 5.0 * 60f64.to_radians().cos();
        let a = s.profile(xt - 1e-9).unwrap();
        let b = s.profile(xt + 1e-9).unwrap();
        assert!((a - b).abs() < 1e-8);
        // points just inside the profile penetrate a little, just outside not at all
        for &x in &[0.0, 1.0, 3.0, 6.0, 12.0] {
            let h = s.profile(x).unwrap();
            assert!(s.penetration(tip, Vec2::new(x, h + 1e-6)).is_some(), "x = {x}");
            assert!(s.penetration(tip, Vec2::new(x, h - 1e-6)).is_none(), "x = {x}");
        }
    }
}
