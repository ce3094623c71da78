//! The 3-DOF arm touch with the adaptive contact loop (`ForceLaw::Adaptive`, default
//! `ContactLoopConfig`) in force mode: the scenario is `softtouch_firmware::touch::touch3`,
//! shared with `touch3` (only the law differs).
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
        ForceLaw::Adaptive,
        Estimator::Reaction,
        &designs::TOUCH3,
        &designs::ARM3,
    )
}
