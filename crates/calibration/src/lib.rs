//! The sensor model: noise characterisation by the Allan variance ([`allan`]), static detection
//! ([`static_detect`]), the in-field calibration fits ([`fong`]), the calibrator's core that
//! applies a calibration ([`core`]) and a synthetic calibration session with known errors
//! ([`session`]).

// Axis loops index several 3-vectors and matrices at once; iterators would hide the maths.
#![allow(clippy::needless_range_loop)]

pub mod allan;
pub mod core;
pub mod fong;
pub mod session;
pub mod static_detect;
#[cfg(test)]
mod test_data;
