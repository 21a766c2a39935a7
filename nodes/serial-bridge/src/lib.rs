//! The serial bridge: reads the sensor unit's frames from a serial port (Bluetooth SPP,
//! USB serial) or a TCP endpoint, and publishes `gait.v1.ImuRaw` with sample times
//! reconstructed from the device's counter ([`clock`]), plus `gait.v1.DeviceInfo`.
pub mod clock;
pub mod core;
pub mod node;
