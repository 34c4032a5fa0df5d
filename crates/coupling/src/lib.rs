//! `nanoindent-coupling`: where the scales meet. The superposition of discrete dislocations and
//! the GIMP continuum (van der Giessen & Needleman 1995), and the pieces of the MD–continuum
//! handshake (zones, grid transfers, velocity averaging) and the detection band that finds the
//! dislocations leaving the atoms.

pub mod detection;
pub mod handshake;
pub mod superposition;
