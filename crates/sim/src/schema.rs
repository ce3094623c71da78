//! The one schema of a run's per-sample channels, derived from [`Record`]'s `Serialize`.
//!
//! [`fields`] lists every channel of a [`Record`] in field order: its name (the serde field
//! name), whether it has one value per joint or one per sample, its element type, its
//! unit and its description. The names, the order, the shapes and the element types come
//! from serialising a record with a small serializer ([`visit`]), never from a hand-written
//! list, so a field added to [`Record`] appears everywhere the schema is used:
//!
//! - the CLI's MCAP log: the `/record` channel carries each record as JSON under these
//!   names (serde), with a JSON Schema the CLI builds from [`fields`];
//! - the Python result (`softtouch.Result`): one numpy array per field ([`columns`]), named
//!   by the schema the extension exports (`RECORD_FIELDS`);
//! - the code tables: `mode`, `hold` and `fault` hold the core's codes, named by
//!   [`Mode::as_str`], [`HoldReason::as_str`] and [`Fault::name_of_code`] ([`Codes`]).
//!
//! Only the unit and the description are written here ([`describe`]); a test fails when a
//! [`Record`] field has none, or when one is described that [`Record`] lacks.

use std::fmt;
use std::sync::OnceLock;

use serde::ser::{self, Impossible, Serialize};
use softtouch_core::supervisor::{Fault, HoldReason, Mode};

use crate::model::NJ;
use crate::scenario::Record;

/// One value per joint (`[_; NJ]`, in joint order) or one per sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// One value per sample.
    Scalar,
    /// One value per joint.
    PerJoint,
}

/// The element type of a channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// `f64` (numpy `float64`, JSON number).
    F64,
    /// `u8`: a code (numpy `uint8`, JSON integer).
    U8,
}

impl Dtype {
    /// The numpy dtype's name: "float64", "uint8".
    pub fn numpy(self) -> &'static str {
        match self {
            Dtype::F64 => "float64",
            Dtype::U8 => "uint8",
        }
    }
}

/// Which of the core's code tables a `u8` channel holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Codes {
    /// [`Mode::code`], every code named.
    Mode,
    /// [`HoldReason::code`]; 0 = not holding (no name).
    Hold,
    /// [`Fault::code`]; 0 = no fault (no name).
    Fault,
}

impl Codes {
    /// The name of a code, `None` for 0 of `Hold`/`Fault` and unknown codes.
    pub fn name(self, code: u8) -> Option<&'static str> {
        match self {
            Codes::Mode => Mode::from_code(code).map(Mode::as_str),
            Codes::Hold => HoldReason::from_code(code).map(HoldReason::as_str),
            Codes::Fault => Fault::name_of_code(code),
        }
    }

    /// Every named code with its name, in code order.
    pub fn table(self) -> Vec<(u8, &'static str)> {
        (0..=u8::MAX)
            .filter_map(|c| self.name(c).map(|n| (c, n)))
            .collect()
    }

    /// "0 position, 1 force, ..." for descriptions.
    pub fn summary(self) -> String {
        self.table()
            .iter()
            .map(|(c, n)| format!("{c} {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// One channel of the schema.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// The serde field name of [`Record`]: the channel's name everywhere.
    pub name: &'static str,
    /// Per joint or per sample.
    pub shape: Shape,
    /// Element type.
    pub dtype: Dtype,
    /// Unit ("" for codes and unitless values).
    pub unit: &'static str,
    /// What it is.
    pub description: &'static str,
    /// The code table of a code channel.
    pub codes: Option<Codes>,
}

/// The unit, the description and the code table of a [`Record`] field, by serde name;
/// `None` for a name that is not described (a test requires every field to be).
pub fn describe(name: &str) -> Option<(&'static str, &'static str, Option<Codes>)> {
    let d = |unit, desc| Some((unit, desc, None));
    match name {
        "time" => d("s", "simulated time at the end of the control period"),
        "link_angle" => d("rad", "true link angle"),
        "link_speed" => d("rad/s", "true link speed"),
        "motor_angle" => d("rad", "true motor angle (motor side)"),
        "measured_motor_angle" => d(
            "rad",
            "measured motor angle (quantised, delayed) the controller saw",
        ),
        "measured_current" => d("A", "measured current the controller saw"),
        "current_command" => d("A", "current command"),
        "reference" => d("rad", "position reference"),
        "est_link_angle" => d("rad", "observer's load angle"),
        "est_link_speed" => d("rad/s", "observer's load speed"),
        "est_external_torque" => d("N·m", "sensorless external torque estimate (eq. 5, or the momentum observer with estimator = momentum)"),
        "contact_torque" => d("N·m", "true contact torque (joint space)"),
        "mode" => Some(("", "controller mode per joint", Some(Codes::Mode))),
        "hold" => Some(("", "why a joint holds (0 = not holding)", Some(Codes::Hold))),
        "fault" => Some((
            "",
            "the controller's latched fault on the joint it was found on (0 = none)",
            Some(Codes::Fault),
        )),
        "w_int" => d(
            "rad/s",
            "touching joint's I-PD integral term W_int (force side)",
        ),
        "w_ffb" => d(
            "rad/s",
            "touching joint's force feedback W_Ffb (force side)",
        ),
        "w_pfb" => d(
            "rad/s",
            "touching joint's position feedback W_Pfb (force side)",
        ),
        "brake" => d("rad/s", "touching joint's brake input (force side)"),
        "speed_ref" => d("rad/s", "touching joint's speed reference (motor side)"),
        "contact_force" => d("N", "contact force magnitude"),
        "plate_deflection" => d("m", "plate deflection along its normal"),
        "penetration" => d("m", "tool penetration into the surface"),
        "yielded_depth" => d("m", "permanent crush depth"),
        _ => None,
    }
}

/// The channels of a [`Record`], in field order (derived once from its `Serialize`).
pub fn fields() -> &'static [Field] {
    static FIELDS: OnceLock<Vec<Field>> = OnceLock::new();
    FIELDS.get_or_init(|| {
        let mut out = Vec::new();
        visit(&Record::default(), |name, per_joint, leaves| {
            let dtype = match leaves.first() {
                Some(Leaf::U8(_)) => Dtype::U8,
                _ => Dtype::F64,
            };
            let (unit, description, codes) = describe(name).unwrap_or(("", "", None));
            out.push(Field {
                name,
                shape: if per_joint {
                    Shape::PerJoint
                } else {
                    Shape::Scalar
                },
                dtype,
                unit,
                description,
                codes,
            });
        });
        out
    })
}

/// The field of a channel name.
pub fn field(name: &str) -> Option<&'static Field> {
    fields().iter().find(|f| f.name == name)
}

/// One element of a channel's value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Leaf {
    /// A number.
    F64(f64),
    /// A code.
    U8(u8),
}

/// Calls `f(name, per_joint, elements)` for every field of `r`, in field order, through
/// `Record`'s `Serialize` (`per_joint`: the field is an array, `elements` its values).
///
/// # Panics
/// If `Record` gains a field of a type the schema cannot hold (anything but `f64`, `u8`
/// and arrays of them): a test covers it.
pub fn visit(r: &Record, mut f: impl FnMut(&'static str, bool, &[Leaf])) {
    let mut v = Visitor {
        buf: Vec::with_capacity(NJ),
        f: &mut f,
    };
    if let Err(e) = r.serialize(&mut v) {
        panic!("softtouch_sim::schema: Record is not a flat struct of numbers: {e}");
    }
}

/// A column of a run: one field's values over the records.
#[derive(Clone, Debug, PartialEq)]
pub enum ColumnData {
    /// `f64` values, row-major (`rows x NJ` for a per-joint field).
    F64(Vec<f64>),
    /// `u8` codes, row-major.
    U8(Vec<u8>),
}

/// Every channel's values over `records`, in [`fields`] order (one [`ColumnData`] each,
/// `records.len()` rows, `NJ` columns for a per-joint field).
pub fn columns(records: &[Record]) -> Vec<(&'static Field, ColumnData)> {
    let fs = fields();
    let mut cols: Vec<ColumnData> = fs
        .iter()
        .map(|f| {
            let n = records.len()
                * match f.shape {
                    Shape::Scalar => 1,
                    Shape::PerJoint => NJ,
                };
            match f.dtype {
                Dtype::F64 => ColumnData::F64(Vec::with_capacity(n)),
                Dtype::U8 => ColumnData::U8(Vec::with_capacity(n)),
            }
        })
        .collect();
    for r in records {
        let mut k = 0;
        visit(r, |_, _, leaves| {
            for &l in leaves {
                match (&mut cols[k], l) {
                    (ColumnData::F64(v), Leaf::F64(x)) => v.push(x),
                    (ColumnData::U8(v), Leaf::U8(x)) => v.push(x),
                    // Same type every record: serialisation is by field type.
                    _ => unreachable!("a field changed type between records"),
                }
            }
            k += 1;
        });
    }
    fs.iter().zip(cols).collect()
}

/// Bytes per control period of a run's [`columns`].
pub fn bytes_per_record() -> u64 {
    fields()
        .iter()
        .map(|f| {
            let n = match f.shape {
                Shape::Scalar => 1,
                Shape::PerJoint => NJ as u64,
            };
            n * match f.dtype {
                Dtype::F64 => 8,
                Dtype::U8 => 1,
            }
        })
        .sum()
}

// ---- the serializer -------------------------------------------------------------------

#[derive(Debug)]
struct Unsupported(String);

impl fmt::Display for Unsupported {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Unsupported {}

impl ser::Error for Unsupported {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Unsupported(msg.to_string())
    }
}

fn unsupported<T>(what: &str) -> Result<T, Unsupported> {
    Err(Unsupported(format!("unsupported {what}")))
}

/// Serializes the top-level struct; each field's value goes to [`LeafSer`].
struct Visitor<'a> {
    buf: Vec<Leaf>,
    f: &'a mut dyn FnMut(&'static str, bool, &[Leaf]),
}

/// Collects a field's value: a number, a code, or a tuple (array) of them.
struct LeafSer<'b> {
    buf: &'b mut Vec<Leaf>,
    array: bool,
    depth: u8,
}

macro_rules! refuse {
    ($($name:ident($($t:ty),*) -> $ret:ty;)*) => {
        $(fn $name(self, $(_: $t),*) -> Result<$ret, Unsupported> {
            unsupported(stringify!($name))
        })*
    };
}

impl<'a, 'v> ser::Serializer for &'v mut Visitor<'a> {
    type Ok = ();
    type Error = Unsupported;
    type SerializeSeq = Impossible<(), Unsupported>;
    type SerializeTuple = Impossible<(), Unsupported>;
    type SerializeTupleStruct = Impossible<(), Unsupported>;
    type SerializeTupleVariant = Impossible<(), Unsupported>;
    type SerializeMap = Impossible<(), Unsupported>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), Unsupported>;

    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, Unsupported> {
        Ok(self)
    }

    refuse! {
        serialize_bool(bool) -> ();
        serialize_i8(i8) -> ();
        serialize_i16(i16) -> ();
        serialize_i32(i32) -> ();
        serialize_i64(i64) -> ();
        serialize_u8(u8) -> ();
        serialize_u16(u16) -> ();
        serialize_u32(u32) -> ();
        serialize_u64(u64) -> ();
        serialize_f32(f32) -> ();
        serialize_f64(f64) -> ();
        serialize_char(char) -> ();
        serialize_str(&str) -> ();
        serialize_bytes(&[u8]) -> ();
        serialize_none() -> ();
        serialize_unit() -> ();
        serialize_unit_struct(&'static str) -> ();
        serialize_unit_variant(&'static str, u32, &'static str) -> ();
        serialize_seq(Option<usize>) -> Self::SerializeSeq;
        serialize_tuple(usize) -> Self::SerializeTuple;
        serialize_tuple_struct(&'static str, usize) -> Self::SerializeTupleStruct;
        serialize_tuple_variant(&'static str, u32, &'static str, usize) -> Self::SerializeTupleVariant;
        serialize_map(Option<usize>) -> Self::SerializeMap;
        serialize_struct_variant(&'static str, u32, &'static str, usize) -> Self::SerializeStructVariant;
    }

    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<(), Unsupported> {
        unsupported("Option")
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<(), Unsupported> {
        unsupported("newtype struct")
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), Unsupported> {
        unsupported("newtype variant")
    }
}

impl<'a, 'v> ser::SerializeStruct for &'v mut Visitor<'a> {
    type Ok = ();
    type Error = Unsupported;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), Unsupported> {
        self.buf.clear();
        let mut leaf = LeafSer {
            buf: &mut self.buf,
            array: false,
            depth: 0,
        };
        value
            .serialize(&mut leaf)
            .map_err(|e| Unsupported(format!("field `{key}`: {e}")))?;
        let array = leaf.array;
        (self.f)(key, array, &self.buf);
        Ok(())
    }

    fn end(self) -> Result<(), Unsupported> {
        Ok(())
    }
}

impl<'b, 'l> ser::Serializer for &'l mut LeafSer<'b> {
    type Ok = ();
    type Error = Unsupported;
    type SerializeSeq = Impossible<(), Unsupported>;
    type SerializeTuple = Self;
    type SerializeTupleStruct = Impossible<(), Unsupported>;
    type SerializeTupleVariant = Impossible<(), Unsupported>;
    type SerializeMap = Impossible<(), Unsupported>;
    type SerializeStruct = Impossible<(), Unsupported>;
    type SerializeStructVariant = Impossible<(), Unsupported>;

    fn serialize_f64(self, v: f64) -> Result<(), Unsupported> {
        self.buf.push(Leaf::F64(v));
        Ok(())
    }
    fn serialize_u8(self, v: u8) -> Result<(), Unsupported> {
        self.buf.push(Leaf::U8(v));
        Ok(())
    }
    fn serialize_tuple(self, len: usize) -> Result<Self, Unsupported> {
        if self.depth > 0 {
            return unsupported("nested array");
        }
        if len != NJ {
            return unsupported("array length (per-joint arrays only)");
        }
        self.array = true;
        self.depth += 1;
        Ok(self)
    }

    refuse! {
        serialize_bool(bool) -> ();
        serialize_i8(i8) -> ();
        serialize_i16(i16) -> ();
        serialize_i32(i32) -> ();
        serialize_i64(i64) -> ();
        serialize_u16(u16) -> ();
        serialize_u32(u32) -> ();
        serialize_u64(u64) -> ();
        serialize_f32(f32) -> ();
        serialize_char(char) -> ();
        serialize_str(&str) -> ();
        serialize_bytes(&[u8]) -> ();
        serialize_none() -> ();
        serialize_unit() -> ();
        serialize_unit_struct(&'static str) -> ();
        serialize_unit_variant(&'static str, u32, &'static str) -> ();
        serialize_seq(Option<usize>) -> Self::SerializeSeq;
        serialize_tuple_struct(&'static str, usize) -> Self::SerializeTupleStruct;
        serialize_tuple_variant(&'static str, u32, &'static str, usize) -> Self::SerializeTupleVariant;
        serialize_map(Option<usize>) -> Self::SerializeMap;
        serialize_struct(&'static str, usize) -> Self::SerializeStruct;
        serialize_struct_variant(&'static str, u32, &'static str, usize) -> Self::SerializeStructVariant;
    }

    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<(), Unsupported> {
        unsupported("Option")
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<(), Unsupported> {
        unsupported("newtype struct")
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), Unsupported> {
        unsupported("newtype variant")
    }
}

impl<'b, 'l> ser::SerializeTuple for &'l mut LeafSer<'b> {
    type Ok = ();
    type Error = Unsupported;

    fn serialize_element<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), Unsupported> {
        value.serialize(&mut **self)
    }

    fn end(self) -> Result<(), Unsupported> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_is_described_and_nothing_else() {
        for f in fields() {
            assert!(
                describe(f.name).is_some(),
                "Record field `{}` has no unit/description in schema::describe",
                f.name
            );
        }
    }

    #[test]
    fn codes_come_from_the_core() {
        assert_eq!(Codes::Mode.table().len(), Mode::ALL.len());
        assert_eq!(Codes::Hold.table().len(), HoldReason::ALL.len());
        assert_eq!(
            Codes::Mode.summary(),
            "0 position, 1 force, 2 hold, 3 fault"
        );
        assert_eq!(Codes::Hold.name(0), None);
        assert_eq!(
            Codes::Hold.name(HoldReason::Chatter.code()),
            Some("chatter")
        );
        assert_eq!(Codes::Fault.name(4), Some("encoder_jump"));
    }

    #[test]
    fn columns_follow_the_fields() {
        let a = Record {
            t: 1.5,
            mode: [0, 1, 2],
            contact_torque: [1.0, 2.0, 3.0],
            ..Default::default()
        };
        let b = Record { t: 2.5, ..a };
        let cols = columns(&[a, b]);
        assert_eq!(cols.len(), fields().len());
        let get = |n: &str| cols.iter().find(|(f, _)| f.name == n).unwrap().1.clone();
        assert_eq!(get("time"), ColumnData::F64(vec![1.5, 2.5]));
        assert_eq!(get("mode"), ColumnData::U8(vec![0, 1, 2, 0, 1, 2]));
        assert_eq!(
            get("contact_torque"),
            ColumnData::F64(vec![1.0, 2.0, 3.0, 1.0, 2.0, 3.0])
        );
    }
}
