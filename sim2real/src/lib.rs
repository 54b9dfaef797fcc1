//! softrod-sim2real: the real arm (Dynamixel XM430 bus and ArUco camera) behind the softrod API.

#[cfg(feature = "camera")]
pub mod camera;
