//! The 3-DOF arm touch with the paper's I-PD and the generalized-momentum observer
//! (`Estimator::Momentum`) instead of eq. 5: `softtouch_firmware::touch::touch3`, as `touch3`
//! with only the estimator changed.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use softtouch_core::supervisor::{Estimator, ForceLaw};

#[allow(dead_code)] // each binary uses its own scenario's constants
mod designs {
    include!(concat!(env!("OUT_DIR"), "/designs.rs"));
}

#[entry]
fn main() -> ! {
    softtouch_firmware::touch::touch3(
        ForceLaw::IPd,
        Estimator::Momentum,
        &designs::TOUCH3,
        &designs::ARM3,
    )
}
