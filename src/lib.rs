pub mod cli;
pub mod dem;
pub mod lab;
pub mod math;
pub mod protocol;
pub mod scene;
pub mod twin;
pub mod units;
