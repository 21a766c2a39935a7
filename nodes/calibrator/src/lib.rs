//! The sensor model: noise characterisation by the Allan variance ([`allan`], [`noise`] =
//! `gait noise`), and (to come) static detection, in-field calibration and the calibrator node.
pub mod allan;
pub mod fong;
pub mod noise;
pub mod plot;
pub mod session;
pub mod static_detect;
