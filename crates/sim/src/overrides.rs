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

use softtouch_core::supervisor::{ControllerConfig, SPEED_BANDWIDTH_RANGE};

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
    merge(table, overrides, section).map_err(|(field, reason)| bad(field, reason))?;
    merged
        .try_into()
        .map_err(|e: toml::de::Error| bad(section.to_string(), one_line(&e.to_string())))
}

/// Merges `over` into `base` (see the module docs); an error carries the dotted key
/// (`path.key`) and the reason.
pub fn merge(base: &mut Table, over: &Table, path: &str) -> Result<(), (String, String)> {
    for (key, value) in over {
        let key_path = format!("{path}.{key}");
        match (base.get_mut(key), value) {
            (Some(Value::Table(b)), Value::Table(o)) => merge(b, o, &key_path)?,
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
                        merge(bt, ot, &format!("{key_path}[{i}]"))?;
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

/// The controller's configuration: `overrides` (a `[controller]` table, a Python dict:
/// the core's field names) merged over `base`, read back and checked by
/// [`ControllerConfig::validate`]. A refused override is named as `controller.<path>`
/// (for an unknown key, a wrong type or a wrong joint count, the first override that is
/// refused on its own), a value out of range with its value. `source` names where the
/// overrides came from (`scenario`, `Controller`).
pub fn controller_config<const N: usize>(
    base: &ControllerConfig<f64, N>,
    overrides: &Table,
    source: &str,
) -> Result<ControllerConfig<f64, N>, SimError> {
    let bad = |field: String, reason: String| SimError::bad(source, field, reason);
    let base_table = to_table(base, source)?;
    let mut merged = base_table.clone();
    merge(&mut merged, overrides, "controller").map_err(|(f, r)| bad(f, r))?;
    let c: ControllerConfig<f64, N> = match read(&merged) {
        Ok(c) => c,
        Err(message) => {
            // Name the key: the first override that alone is refused.
            let mut all = Vec::new();
            leaves(overrides, "", &mut all);
            let culprit = all.iter().find_map(|(path, value)| {
                let mut one = base_table.clone();
                merge(&mut one, &single(path, value), "controller").ok()?;
                read::<ControllerConfig<f64, N>>(&one)
                    .err()
                    .map(|m| (path.clone(), m))
            });
            return Err(match culprit {
                Some((path, m)) => bad(format!("controller.{path}"), m),
                None => bad("controller".into(), message),
            });
        }
    };
    c.validate().map_err(|e| controller_error(e, &c, source))?;
    Ok(c)
}

/// The core's rejection of `c` (by [`ControllerConfig::validate`] or `Controller::new`)
/// as the sim's error: the field as its path in the `[controller]` table, the reason and
/// the value.
pub fn controller_error<const N: usize>(
    e: softtouch_core::Error,
    c: &ControllerConfig<f64, N>,
    source: &str,
) -> SimError {
    use softtouch_core::Error;
    let field = controller_field(e.field());
    let what = match e {
        Error::NonFinite(_) => "not finite",
        Error::OutOfRange(_) => "out of range",
        Error::Unstable(_) => "no stable design for these parameters",
    };
    let value = to_table(c, source)
        .ok()
        .and_then(|t| value_at(&t, &field["controller.".len()..]));
    let mut reason = match value {
        Some(v) => format!("{what} (got {v})"),
        None => what.to_string(),
    };
    if field == "controller.speed_bandwidth" && matches!(e, Error::OutOfRange(_)) {
        let (high, high_compensated) = SPEED_BANDWIDTH_RANGE;
        reason.push_str(&format!(
            ": accepted up to {:.0} rad/s ({high}/dt), where the loop with one period of \
             measurement delay is still stable, or {:.0} rad/s ({high_compensated}/dt) with \
             compensate_delay = true",
            high / c.dt,
            high_compensated / c.dt
        ));
    }
    let empty_window = (0..N).any(|i| c.limits.position_min[i] >= c.limits.position_max[i]);
    if field == "controller.limits.position_min" && empty_window {
        reason.push_str(": must be below limits.position_max, joint by joint");
    }
    SimError::bad(source, field, reason)
}

fn to_table<S: Serialize>(c: &S, source: &str) -> Result<Table, SimError> {
    Table::try_from(c).map_err(|e| {
        SimError::bad(
            source,
            "controller",
            format!(
                "cannot write the configuration as TOML: {}",
                one_line(&e.to_string())
            ),
        )
    })
}

fn read<T: DeserializeOwned>(t: &Table) -> Result<T, String> {
    Value::Table(t.clone())
        .try_into()
        .map_err(|e: toml::de::Error| one_line(e.message()))
}

/// The paths (`limits.contact_torque`) and values of `t`'s non-table entries.
fn leaves(t: &Table, prefix: &str, out: &mut Vec<(String, Value)>) {
    for (k, v) in t {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Table(sub) if !sub.is_empty() => leaves(sub, &path, out),
            _ => out.push((path, v.clone())),
        }
    }
}

/// A table holding only `value` at `path`.
fn single(path: &str, value: &Value) -> Table {
    let mut keys: Vec<&str> = path.split('.').collect();
    let last = keys.pop().unwrap_or_default();
    let mut t = Table::new();
    t.insert(last.to_string(), value.clone());
    for k in keys.into_iter().rev() {
        let mut outer = Table::new();
        outer.insert(k.to_string(), Value::Table(t));
        t = outer;
    }
    t
}

/// The value at `path` (`limits.contact_torque`) in `t`, as TOML.
fn value_at(t: &Table, path: &str) -> Option<String> {
    let mut v: Option<&Value> = None;
    let mut table = Some(t);
    for k in path.split('.') {
        v = table?.get(k);
        table = v.and_then(|x| x.as_table());
    }
    v.map(|x| x.to_string())
}

/// The `[controller]` path of a field the core names (`config.limits.contact_torque`,
/// `force.k_fs2`, `observer.bandwidth`), with the `controller.` prefix.
fn controller_field(core: &str) -> String {
    let f = core.strip_prefix("config.").unwrap_or(core);
    let path = match f {
        "observer.bandwidth" => "observer_bandwidth".to_string(),
        "speed_loop.bandwidth" => "speed_bandwidth".to_string(),
        _ => match f.strip_prefix("drive.") {
            Some(rest) => format!("drives.{rest}"),
            None => f.to_string(),
        },
    };
    format!("controller.{path}")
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
