pub mod cli;
pub mod dem;
pub mod math;
pub mod protocol;
pub mod scene;
pub mod units;
