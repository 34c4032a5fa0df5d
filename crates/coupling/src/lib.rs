//! `nanoindent-coupling`: where the scales meet. The superposition of discrete dislocations and
//! the GIMP continuum (van der Giessen & Needleman 1995).

pub mod superposition;
