//! Arbitrary text as a scenario TOML and as a URDF + drive file: parsing returns a
//! value or an error, never panics. `cargo +nightly fuzz run parse_inputs`
#![no_main]

use libfuzzer_sys::fuzz_target;
use softtouch_sim::model::{BUNDLED_DRIVE, BUNDLED_URDF};
use softtouch_sim::{ArmModel, ScenarioConfig};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = ScenarioConfig::from_toml_str(text, "fuzz.toml");
    let _ = ArmModel::from_strs(text, "fuzz.urdf", BUNDLED_DRIVE, "bundled");
    let _ = ArmModel::from_strs(BUNDLED_URDF, "bundled", text, "fuzz.toml");
});
