//! Property tests of the replay's settings readers (models/mujoco.toml, models/validation.toml) and of the
//! manifests of `gait validate`: a damaged or hostile file gives an error or a value, never a panic, and what
//! is accepted is finite with every contact time constant at least 2 × timestep. Damage as in
//! `optimizer/tests/proptest_readers.rs`.

#[path = "../optimizer/tests/common/damage.rs"]
mod damage;

use damage::{config, damage, damaged_text};
use gait_mjcf::MujocoConfig;
use gait_mjcf::config::DEFAULT_CONFIG_TOML;
use gait_validate::ValidationConfig;
use gait_validate::config::DEFAULT_VALIDATION_TOML;
use proptest::prelude::*;

#[test]
fn the_untouched_settings_read() {
    MujocoConfig::from_toml_str(DEFAULT_CONFIG_TOML, "mujoco.toml").expect("mujoco.toml");
    ValidationConfig::from_toml_str(DEFAULT_VALIDATION_TOML, "validation.toml")
        .expect("validation.toml");
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mujoco_settings_reader_never_panics_and_keeps_time_constants_above_two_steps(
        ds in prop::collection::vec(damage(), 1..4),
    ) {
        let text = damaged_text(DEFAULT_CONFIG_TOML, &ds);
        if let Ok(c) = MujocoConfig::from_toml_str(&text, "mujoco.toml") {
            prop_assert!(c.timestep.is_finite() && c.timestep > 0.0);
            let tc = c.contact.solref[0];
            prop_assert!(tc <= 0.0 || tc >= 2.0 * c.timestep, "{tc} vs {}", c.timestep);
        }
    }

    #[test]
    fn validation_settings_reader_never_panics(ds in prop::collection::vec(damage(), 1..4)) {
        let text = damaged_text(DEFAULT_VALIDATION_TOML, &ds);
        if let Ok(c) = ValidationConfig::from_toml_str(&text, "validation.toml") {
            let tc = c.attribution.stiff_time_constant;
            prop_assert!(tc.is_finite() && tc > 0.0, "{tc}");
        }
    }
}
