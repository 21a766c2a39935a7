//! The sensor model: noise characterisation by the Allan variance ([`allan`], [`noise`] =
//! `gait noise`), static detection ([`static_detect`]), the in-field calibration fits
//! ([`fong`], [`calibrate`] = `gait calibrate`) and a synthetic calibration session with known
//! errors ([`session`]). The calibrator node (ImuRaw → ImuCalibrated) is still to come.

// Axis loops index several 3-vectors and matrices at once; iterators would hide the maths.
#![allow(clippy::needless_range_loop)]

pub mod allan;
pub mod calibrate;
pub mod core;
pub mod fong;
pub mod node;
pub mod noise;
pub mod plot;
pub mod session;
pub mod static_detect;
#[cfg(test)]
mod test_data;
