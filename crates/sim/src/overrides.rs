//! Partial configurations over full ones: a table of overrides (from a TOML file, a
//! Python dict or keyword arguments) deep-merged over a configuration's defaults, so the
//! defaults live only where the configuration type defines them.
//!
//! [`with_overrides`] serialises the base configuration, merges the overrides over it key
//! by key (tables recursively, so `{limits = {contact_torque = 100}}` changes one limit)
//! and deserialises the result: a misspelt or unknown key is refused by the type's
//! `deny_unknown_fields` with the key's name, a wrong type or a wrong joint count by
//! serde. A scalar given for a per-joint array is repeated for every joint
//! (`force_ref = -20` sets all joints); an array of tables of the right length (the
//! drives) is merged element by element. Values are not validated here: the type's
//! constructor does that.

use serde::de::DeserializeOwned;
use serde::Serialize;
use toml::{Table, Value};

use crate::error::SimError;

/// `base` with `overrides` merged over it (see the module docs). `source` names where the
/// overrides came from (a file, `Controller`, ...) and `section` the table (`controller`)
/// in errors.
pub fn with_overrides<T: Serialize + DeserializeOwned>(
    base: &T,
    overrides: &Table,
    source: &str,
    section: &str,
) -> Result<T, SimError> {
    let bad = |field: String, reason: String| SimError::BadValue {
        file: source.to_string(),
        field,
        reason,
    };
    let mut merged = Value::try_from(base).map_err(|e| {
        bad(
            section.to_string(),
            format!("cannot serialise the defaults: {e}"),
        )
    })?;
    let Value::Table(table) = &mut merged else {
        return Err(bad(section.to_string(), "is not a table".into()));
    };
    merge_table(table, overrides, section).map_err(|(field, reason)| bad(field, reason))?;
    merged
        .try_into()
        .map_err(|e: toml::de::Error| bad(section.to_string(), one_line(&e.to_string())))
}

/// Merges `over` into `base`; errors carry the dotted key.
fn merge_table(base: &mut Table, over: &Table, path: &str) -> Result<(), (String, String)> {
    for (key, value) in over {
        let key_path = format!("{path}.{key}");
        match (base.get_mut(key), value) {
            (Some(Value::Table(b)), Value::Table(o)) => merge_table(b, o, &key_path)?,
            (Some(Value::Table(_)), other) => {
                return Err((
                    key_path,
                    format!("expected a table of fields, got {}", other.type_str()),
                ))
            }
            (Some(Value::Array(b)), Value::Array(o))
                if b.len() == o.len()
                    && o.iter()
                        .zip(b.iter())
                        .all(|(x, y)| x.is_table() && y.is_table()) =>
            {
                // per-joint tables (drives): merged element by element
                for (i, (bi, oi)) in b.iter_mut().zip(o).enumerate() {
                    if let (Value::Table(bt), Value::Table(ot)) = (bi, oi) {
                        merge_table(bt, ot, &format!("{key_path}[{i}]"))?;
                    }
                }
            }
            (Some(Value::Array(b)), v) if !matches!(v, Value::Array(_)) => {
                // one value for every joint
                let n = b.len();
                *b = vec![v.clone(); n];
            }
            (Some(slot), v) => *slot = v.clone(),
            // an optional field the defaults leave out (or an unknown one: refused when
            // the merged table is read back)
            (None, v) => {
                base.insert(key.clone(), v.clone());
            }
        }
    }
    Ok(())
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use softtouch_core::supervisor::{ControllerConfig, ForceLaw};
    use softtouch_core::JointDrive;

    fn base() -> ControllerConfig<f64, 3> {
        let d = JointDrive::example();
        ControllerConfig::new(1e-3, [d, d, d])
    }

    fn table(text: &str) -> Table {
        text.parse().unwrap()
    }

    #[test]
    fn nothing_over_the_defaults_is_the_defaults() {
        let b = base();
        assert_eq!(
            with_overrides(&b, &Table::new(), "t", "controller").unwrap(),
            b
        );
    }

    #[test]
    fn nested_keys_change_only_themselves() {
        let b = base();
        let over = table(
            "force_law = \"adaptive\"\nforce_ref = -12.0\n[limits]\ncontact_torque = 99.0\nposition_min = [-1.0, -2.0, -3.0]\n[contact]\nfixed_stiffness = 1e4",
        );
        let c = with_overrides(&b, &over, "t", "controller").unwrap();
        let mut want = b;
        want.force_law = ForceLaw::Adaptive;
        want.force_ref = [-12.0; 3];
        want.limits.contact_torque = 99.0;
        want.limits.position_min = [-1.0, -2.0, -3.0];
        want.contact.fixed_stiffness = Some(1e4);
        assert_eq!(c, want);
        // one field of the second drive
        let over = table("[[drives]]\n[[drives]]\nstiffness = 1.5e4\n[[drives]]");
        let c = with_overrides(&b, &over, "t", "controller").unwrap();
        let mut want = b;
        want.drives[1].stiffness = 1.5e4;
        assert_eq!(c, want);
    }

    #[test]
    fn misspelt_and_mistyped_keys_are_refused_by_name() {
        let b = base();
        let e = with_overrides(&b, &table("onset_fractoin = 0.3"), "f.toml", "controller")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("onset_fractoin") && e.starts_with("f.toml"),
            "{e}"
        );
        let e = with_overrides(&b, &table("limits = 3"), "f.toml", "controller")
            .unwrap_err()
            .to_string();
        assert!(e.contains("controller.limits"), "{e}");
        let e = with_overrides(&b, &table("force_ref = [1.0, 2.0]"), "f.toml", "controller")
            .unwrap_err()
            .to_string();
        assert!(e.contains("3 elements"), "{e}");
        let e = with_overrides(&b, &table("force_law = \"pid\""), "f.toml", "controller")
            .unwrap_err()
            .to_string();
        assert!(e.contains("pid"), "{e}");
    }
}
