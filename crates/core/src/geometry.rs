//! Small 2D types: vectors and matrices (glam, f64) and a symmetric 2×2 tensor.

/// A 2D vector (Å, Å/ps, eV/Å … depending on use).
pub type Vec2 = glam::DVec2;

/// A general 2×2 matrix (column-major, glam), e.g. a deformation gradient.
pub type Mat2 = glam::DMat2;

/// A symmetric 2×2 tensor (stress, strain) stored as its three independent components.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sym2 {
    /// xx component.
    pub xx: f64,
    /// yy component.
    pub yy: f64,
    /// xy (= yx) component.
    pub xy: f64,
}

impl Sym2 {
    /// The zero tensor.
    pub const ZERO: Sym2 = Sym2 { xx: 0.0, yy: 0.0, xy: 0.0 };

    /// Builds a tensor from its components.
    pub const fn new(xx: f64, yy: f64, xy: f64) -> Self {
        Sym2 { xx, yy, xy }
    }

    /// The symmetric part of a general matrix, ½(A + Aᵀ).
    pub fn sym(a: Mat2) -> Self {
        Sym2 { xx: a.x_axis.x, yy: a.y_axis.y, xy: 0.5 * (a.y_axis.x + a.x_axis.y) }
    }

    /// The symmetric outer product ½(a⊗b + b⊗a).
    pub fn sym_outer(a: Vec2, b: Vec2) -> Self {
        Sym2 { xx: a.x * b.x, yy: a.y * b.y, xy: 0.5 * (a.x * b.y + a.y * b.x) }
    }

    /// Trace.
    pub fn trace(&self) -> f64 {
        self.xx + self.yy
    }

    /// Double contraction A:B.
    pub fn ddot(&self, other: &Sym2) -> f64 {
        self.xx * other.xx + self.yy * other.yy + 2.0 * self.xy * other.xy
    }

    /// Frobenius norm √(A:A).
    pub fn norm(&self) -> f64 {
        self.ddot(self).sqrt()
    }

    /// Tensor applied to a vector, A·v.
    pub fn dot(&self, v: Vec2) -> Vec2 {
        Vec2::new(self.xx * v.x + self.xy * v.y, self.xy * v.x + self.yy * v.y)
    }

    /// As a general matrix.
    pub fn to_mat2(&self) -> Mat2 {
        Mat2::from_cols(Vec2::new(self.xx, self.xy), Vec2::new(self.xy, self.yy))
    }
}

impl std::ops::Add for Sym2 {
    type Output = Sym2;
    fn add(self, o: Sym2) -> Sym2 {
        Sym2::new(self.xx + o.xx, self.yy + o.yy, self.xy + o.xy)
    }
}

impl std::ops::Sub for Sym2 {
    type Output = Sym2;
    fn sub(self, o: Sym2) -> Sym2 {
        Sym2::new(self.xx - o.xx, self.yy - o.yy, self.xy - o.xy)
    }
}

impl std::ops::Mul<f64> for Sym2 {
    type Output = Sym2;
    fn mul(self, s: f64) -> Sym2 {
        Sym2::new(self.xx * s, self.yy * s, self.xy * s)
    }
}

impl std::ops::AddAssign for Sym2 {
    fn add_assign(&mut self, o: Sym2) {
        *self = *self + o;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sym_of_matrix_and_outer_product_agree() {
        let a = Vec2::new(1.0, 2.0);
        let b = Vec2::new(-3.0, 0.5);
        let outer = Mat2::from_cols(a * b.x, a * b.y); // a ⊗ b
        assert_eq!(Sym2::sym(outer), Sym2::sym_outer(a, b));
        let s = Sym2::new(1.0, 2.0, 3.0);
        assert_eq!(s.to_mat2() * b, s.dot(b));
        assert!((s.norm() - (1.0f64 + 4.0 + 18.0).sqrt()).abs() < 1e-15);
    }
}
